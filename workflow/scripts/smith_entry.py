"""One campaign entry by the fast model (rule smith_entry): paired runs of the Smith layered
model until the campaign's targets answer max ADM (and MDM for conductors) over the headline
lobe, or its photon cap (simcore.pilot.model_bound)."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.pilot import FAST_MODEL, model_bound  # noqa: E402
from simcore.scene import load_scene  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
cfg = sm.params.settings
targets, cells = wfcommon.campaign_answer_settings(sm.params.targets, sm.params.cells)
scene = load_scene(sm.input.scene)
with open(sm.log[0], "w") as log:
    bound = model_bound(scene, float(sm.params.theta_deg), model=FAST_MODEL, photons=int(cfg["photons"]),
                        max_photons=int(cfg["max_photons"]), targets=targets, cells=cells,
                        fraction=float(sm.params.headline), seed=int(sm.params.seed), workers=1,
                        max_interactions=int(sm.params.max_interactions))
    bound.update(scene=scene.name, theta_deg=float(sm.params.theta_deg))
    for q in ("adm", "mdm"):
        if q in bound["lobe"]:
            e = bound["lobe"][q]
            print(f"{q}: {100 * e['value']:.3f}% [{100 * e['low']:.3f}, {100 * e['high']:.3f}] status={e['status']}",
                  file=log)
    print(f"photons {bound['photons']} in {bound['runs']} runs, {bound['cpu_s']:.1f} s", file=log)
    wfcommon.write_text_atomic(sm.output[0], json.dumps(bound, indent=1))
