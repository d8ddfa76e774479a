"""One virtual-ellipsometer simulation: a surface at one incidence angle (rule ellipsometry_simulate).

Sandpaper: ``meshes`` realisations of configs/sandpaper/<name>.yaml (seeds seed, seed+1, ...),
one batch each; Beckmann gold: the scene's mesh in ``batches`` batches.  Writes the detector sums
(``measurement.npz``, see simcore.ellipsometry.save_measurement), the long AOP/DOLP table
(``table.csv``, simcore.ellipsometry.instrument.Measurement.table) and ``summary.json`` (counters,
leak diagnostics, energy split, instrument, timings).
"""

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.ellipsometry.instrument import Instrument  # noqa: E402
from simcore.ellipsometry import run_sandpaper, run_scene_ellipsometer, save_measurement  # noqa: E402
from simcore.run import package_versions, write_json  # noqa: E402
from simcore.scene import load_scene  # noqa: E402
from simcore.surfaces.sandpaper import load_spec  # noqa: E402


def instrument_for(theta_deg, settings):
    return Instrument.around_specular(
        float(theta_deg), float(settings["exit_half_range_deg"]), float(settings["exit_step_deg"]),
        acceptance_deg=tuple(float(a) for a in settings["acceptance_deg"]), wavelength_nm=float(settings["wavelength_nm"]))


def simulate(kind, source, surface, theta_deg, seed, settings, max_interactions, out_npz, out_table, out_summary, log=sys.stdout):
    t0 = time.perf_counter()
    ins = instrument_for(theta_deg, settings)
    photons = int(settings["photons"])
    if kind == "sandpaper":
        spec = load_spec(source)
        meas, info = run_sandpaper(spec, ins, photons, seed, meshes=int(settings["meshes"]), workers=1,
                                   max_interactions=max_interactions)
    else:
        scene = load_scene(source)
        meas, info = run_scene_ellipsometer(scene, ins, photons, seed, batches=int(settings["batches"]), workers=1,
                                            max_interactions=max_interactions)
    c = info["counters"]
    print(f"{surface} theta={theta_deg:g}: {photons} photons in {info['trace_s']:.1f} s; counters {c}; "
          f"diagnostics {info['diagnostics']}", file=log)
    save_measurement(meas, out_npz)
    table = meas.table(surface)
    with wfcommon.atomic_output(out_table) as tmp:
        table.to_csv(tmp, index=False, float_format="%.8g")
    info.update(surface_name=surface, kind=kind, source=str(source), theta_deg=float(theta_deg),
                instrument=ins.to_dict(), versions=package_versions(), total_s=time.perf_counter() - t0,
                leak_fraction=(c["leaked"] + info["diagnostics"]["side_mismatch"]) / max(c["hit"], 1))
    write_json(Path(out_summary), info)


if "snakemake" in globals():
    sm = snakemake  # noqa: F821
    with open(sm.log[0], "w") as log:
        simulate(sm.params.kind, sm.input.source, sm.wildcards.esurface, float(sm.params.theta_deg), int(sm.params.seed),
                 sm.params.settings, int(sm.params.max_interactions), sm.output.npz, sm.output.table, sm.output.summary, log)
