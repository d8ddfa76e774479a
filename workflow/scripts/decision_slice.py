"""One slice of the decision map (rule decision_slice): one stack at one incidence angle, every
(top-layer alpha, bottom-layer alpha) cell decided by the fast model.

A cell's scene is the stack with those roughnesses; paired runs of the Smith model are added
until the simultaneous interval of max ADM over the headline lobe excludes every decision level
(``decision_map.levels``) or the cell's photon cap is reached (simcore.pilot.model_bound): cells
far from a contour stop after the first run, those near one get more photons.
"""

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.pilot import FAST_MODEL, model_bound  # noqa: E402
from simcore.scene import scene_from_dict  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
cfg = sm.params.settings
targets, cells = wfcommon.campaign_answer_settings(sm.params.targets, cfg["cells"])  # the map's own cells
theta = float(sm.params.theta_deg)
stack = sm.wildcards.stack
out = {"stack": stack, "layers": sm.params.layers, "theta_deg": theta, "levels": cfg["levels"], "model": FAST_MODEL,
       "alphas": cfg["alphas"], "fraction": float(sm.params.headline), "confidence": targets.confidence, "cells": []}
t0 = time.perf_counter()
with open(sm.log[0], "w") as log:
    for i, a_top in enumerate(cfg["alphas"]):
        for j, a_bottom in enumerate(cfg["alphas"]):
            top, bottom = (dict(layer, roughness=a) for layer, a in zip(sm.params.layers, (a_top, a_bottom)))
            scene = scene_from_dict({"name": f"{stack}_top{a_top:g}_bottom{a_bottom:g}", "layers": [top, bottom],
                                     "wavelengths_nm": cfg["wavelengths_nm"], "polarisation": "both",
                                     "sensor": {"resolution": int(cfg["sensor"])}})
            bound = model_bound(scene, theta, model=FAST_MODEL, photons=int(cfg["photons"]),
                                max_photons=int(cfg["max_photons"]), levels=cfg["levels"],
                                targets=targets, cells=cells, fraction=float(sm.params.headline),
                                quantity="adm", seed=int(sm.params.seed) + len(cfg["alphas"]) * i + j, workers=1,
                                max_interactions=int(sm.params.max_interactions))
            cell = {"alpha_top": a_top, "alpha_bottom": a_bottom}
            cell.update({k: bound[k] for k in ("value", "low", "high", "photons", "runs", "cpu_s", "wall_s", "decided")})
            if "mdm" in bound["lobe"]:
                cell.update({f"mdm_{k}": bound["lobe"]["mdm"][k] for k in ("value", "low", "high")})
            out["cells"].append(cell)
            print(json.dumps(cell), file=log, flush=True)
    out["wall_s"] = time.perf_counter() - t0
    out["cpu_s"] = sum(c["cpu_s"] for c in out["cells"])
    wfcommon.write_text_atomic(sm.output[0], json.dumps(out, indent=1))
