"""Compare the runs of one case with SCATMECH (simcore.analysis.scatmech_compare.compare_runs).

Writes ``comparison.json`` (metrics with Monte Carlo errors, s3 statistics, shadowing table) and
``images.npz`` (mean simulated Stokes images and the references, for the figures); prints the
metrics with their standard errors to the log.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.analysis import scatmech_compare as scm  # noqa: E402
from simcore.scene import load_scene  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
case_name = sm.wildcards.scmcase
with open(sm.log[0], "w") as log:
    scenes = [load_scene(p) for p in sm.input.scenes]
    run_dirs = [str(Path(p).parent) for p in sm.input.summaries]
    case = scm.case_from_scene(scenes[0], float(sm.params.theta_deg), name=case_name)
    print(f"case {case}", file=log)
    result = scm.compare_runs(case, run_dirs, scenes=scenes, fraction=float(sm.params.fraction),
                              n_sub=int(sm.params.n_sub), rebin=int(sm.params.rebin),
                              n_azimuth=int(sm.params.n_azimuth))
    m = result["single_vs_scatmech"]
    print(f"{len(run_dirs)} runs on {result['n_meshes']} meshes, lobe {m['n_pixels']} cells of "
          f"{result['grid']['resolution']}^2", file=log)
    for key in scm.METRICS:
        v = m[key]
        print(f"  {key:10s} = {v['value']:.5f} +- {v['se']:.5f} (SE)   noise floor {v['floor']:.5f}, "
              f"photon-only floor {v['photon_floor']:.5f}", file=log)
    print(f"  pass: {result['pass']}", file=log)
    for ch, s3 in result["s3"].items():
        if isinstance(s3, dict):
            print(f"  s3 {ch}: max|s3|/s0 = {s3['max_abs_s3_over_s0']:.3g} +- {s3['max_abs_s3_over_s0_se']:.2g}, "
                  f"odd part = {s3['odd_s3_over_s0']:.3g} +- {s3['odd_s3_over_s0_se']:.2g}", file=log)
    scm.write_json(sm.output.json, result)
    full, coarse = result["_images_full"], result["_images"]
    arrays = {f"full_{k}": v for k, v in full.items() if v is not None}
    arrays.update({f"grid_{k}": v for k, v in coarse.items() if v is not None})
    with wfcommon.atomic_output(sm.output.images) as tmp:
        np.savez_compressed(tmp, **arrays)
