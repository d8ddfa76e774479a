"""What the planner's exact skips save on one campaign scene (issue: simulate only what is needed).

Two in-process runs, one worker, the same seed and photon count, on the campaign's own scene
file (preset mesh and sensor): with the plan (exact skips taken) and with every exact skip
off (all wavelengths traced, Mueller matrices accumulated, the lower sensor kept).  The time
compared is the photon tracing time (``timing.photon_trace_s``: Embree build and mesh
excluded, they are the same in both); medians of ``repeats`` alternating pairs.
"""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from simcore.plan import make_plan
from simcore.run import RunOptions, run_scene
from simcore.scene import load_scene

sm = snakemake  # noqa: F821  (injected by Snakemake)
scene = load_scene(sm.input.scene)
opts = RunOptions(theta_deg=float(sm.params.theta_deg), photons=int(sm.params.photons), seed=17, workers=1)
plan = make_plan(scene)
without = replace(plan, traced_channels=len(scene.wavelengths_nm), mueller=plan.polarised,
                  lower_sensor=scene.transmissive_bottom)
repeats = int(sm.params.repeats)
with open(sm.log[0], "w") as log:
    samples = {"with_skips": [], "without_skips": []}
    for _ in range(repeats):  # alternating, so that a drift of the machine's speed hits both alike
        for label, p in (("with_skips", plan), ("without_skips", without)):
            s = run_scene(scene, opts, plan=p)
            samples[label].append(s["timing"]["photon_trace_s"])
            print(label, json.dumps(s["timing"]), file=log, flush=True)
    times = {label: float(np.median(v)) for label, v in samples.items()}
Path(sm.output[0]).write_text(json.dumps({
    "scene": scene.name, "theta_deg": opts.theta_deg, "photons": opts.photons,
    "time_with_skips_s": times["with_skips"], "time_without_skips_s": times["without_skips"],
    "speedup": times["without_skips"] / times["with_skips"], "repeats": repeats, "samples_s": samples,
    "skipped": [s.effect for s in plan.skipped if s.exact],
}, indent=1))
