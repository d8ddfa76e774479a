"""The planner's decisions for one campaign scene (rule planner_scene): at every campaign angle and
every tolerance, the plan of `simcore run --tolerance TOL` - the fast model first, the
brute-force pilot only where it does not decide (simcore.pilot.apply_pilot).  The fast model's
model-discrepancy margin is this simulation's held-out one (rule fast_margin: measured on the
other simulations' entries)."""

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.pilot import FastPilot, apply_pilot  # noqa: E402
from simcore.plan import make_plan  # noqa: E402
from simcore.run import RunOptions  # noqa: E402
from simcore.scene import load_scene  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
acc = sm.params.settings
targets, cells = wfcommon.campaign_answer_settings(sm.params.targets, sm.params.cells)
scene = load_scene(sm.input.scene)
discrepancy = float(wfcommon.read_json(sm.input.margin)["held_out"].get(scene.name, float("inf")))
fast = FastPilot(photons=int(acc["fast_photons"]), max_photons=int(acc["fast_max_photons"]), targets=targets,
                 cells=cells, fraction=float(sm.params.headline), discrepancy=discrepancy)
decisions = []
with open(sm.log[0], "w") as log:
    for theta in sm.params.thetas_deg:
        for tol in acc["tolerances"]:
            opts = RunOptions(theta_deg=float(theta), photons=int(acc["pilot_photons"]), seed=1, workers=1,
                              tolerance=float(tol))
            plan = make_plan(scene)
            t0 = time.perf_counter()
            if acc["pilot"]:
                plan = apply_pilot(scene, plan, opts, fast, brute_photons=int(acc["pilot_photons"]))
            decisions.append({"theta_deg": float(theta), "tolerance": float(tol), "wall_s": time.perf_counter() - t0,
                              "plan": plan.to_dict()})
            p = plan.pilot or {}
            print(f"theta {theta:g} tol {tol:g}: {p.get('decision')} by {p.get('decided_by')} on {p.get('bound')}",
                  file=log, flush=True)
    wfcommon.write_text_atomic(sm.output[0], json.dumps({"scene": scene.name, "decisions": decisions}, indent=1))
