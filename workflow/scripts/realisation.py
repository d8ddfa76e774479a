"""Does the surface realisation matter for ADM? (rule realisation)

The campaign's own scene is run at one angle on several independent heightfield realisations
(``mesh.seed``), each with the same photons, seeds and batches; each gives the headline max ADM
(and MDM) with its interval (simcore/analysis/answer.py). If the realisations' intervals
overlap pairwise, the patch-to-patch variation of the facets (a 1000-wave patch deviates a few
per cent from Beckmann over a lobe) is below what the campaign resolves: ADM is a ratio of two
BRDFs of one surface, so much of it cancels. If they do not, batches would have to use
independent mesh seeds for the interval to cover it.
"""

import json
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.analysis.answer import entry_answer  # noqa: E402
from simcore.run import RunOptions, run_scene  # noqa: E402
from simcore.scene import load_scene  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
cfg = sm.params.settings
targets, cells = wfcommon.campaign_answer_settings(sm.params.targets, sm.params.cells)
headline = float(sm.params.headline)
scene = load_scene(sm.input.scene)
work = Path(sm.output.json).with_suffix("")
chunks = int(cfg["chunks"])
rows = []
with open(sm.log[0], "w") as log:
    for mesh_seed in cfg["mesh_seeds"]:
        variant = replace(scene, mesh=replace(scene.mesh, seed=int(mesh_seed)))
        dirs = []
        for c in range(chunks):
            d = work / f"mesh{mesh_seed}" / f"chunk{c}"
            opts = RunOptions(theta_deg=float(cfg["theta_deg"]), photons=int(sm.params.photons_per_chunk),
                              seed=wfcommon.chunk_seed(scene.name, wfcommon.theta_label(cfg["theta_deg"]), c), workers=1,
                              batch_images=True, chunk_photons=int(sm.params.chunk_photons),
                              batches=int(sm.params.batches), event_mixture=float(sm.params.event_mixture))
            run_scene(variant, opts, d)
            dirs.append(d)
        answer = entry_answer(dirs, wfcommon.read_json(dirs[0] / "summary.json"), targets, [headline],
                              [cells], headline)
        lobe = answer["grids"]["polar"]["lobes"][f"{headline:g}"]
        row = {"mesh_seed": int(mesh_seed), "photons": answer["photons"],
               **{q: {k: lobe[q][k] for k in ("value", "low", "high", "status")} for q in ("adm", "mdm") if q in lobe}}
        rows.append(row)
        print(json.dumps(row), file=log, flush=True)
overlap = {}
for q in ("adm", "mdm"):
    if q in rows[0]:
        overlap[q] = all(a[q]["low"] <= b[q]["high"] and b[q]["low"] <= a[q]["high"] for a in rows for b in rows)
wfcommon.write_text_atomic(sm.output.json, json.dumps({"scene": scene.name, "theta_deg": float(cfg["theta_deg"]),
                                                       "realisations": rows, "intervals_overlap": overlap}, indent=1))
