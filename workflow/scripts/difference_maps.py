"""Difference statistics and maps of one campaign entry.

* ``stats["answer"]``: the max ADM/MDM with 95 % intervals and statuses on the analysis cells
  (polar, and the Cartesian ``extra_grids`` for comparison) at every lobe threshold
  (simcore/analysis/answer.py, docs/statistics.md);
* ``stats["answer_sim_level"]``: the same on the polar cells at confidence ``1 - (1 - c) / A``
  for the simulation's ``A`` angles, so that the maxima over its angles hold jointly at ``c``
  (the per-simulation values of the summary);
* the maps, lobe geometry, projected-lobe statistics and single-scattering check on the map grid
  (simcore/analysis/difference.py).
"""

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.analysis.answer import binned_batches, entry_answer  # noqa: E402
from simcore.analysis.difference import analyse_run  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
with open(sm.log[0], "w") as log:
    merged = Path(sm.input.summary).parent
    thresholds = [float(t) for t in sm.params.thresholds]
    fractions = sorted({*thresholds, *(float(t) for t in sm.params.curve_thresholds)})
    headline = float(sm.params.headline)
    stats, maps = analyse_run(merged, int(sm.params.map_grid), thresholds)
    stats["theta_label"] = sm.wildcards.theta
    chunk_dirs = [Path(p).parent for p in sm.input.cells]
    first = wfcommon.read_json(chunk_dirs[0] / "summary.json")
    targets, _ = wfcommon.campaign_answer_settings(sm.params.targets, dict(sm.params.cells), adaptive=True)
    specs = wfcommon.campaign_cell_specs(dict(sm.params.cells), sm.params.extra_dtheta_deg, sm.params.extra_grids)
    batches = binned_batches(chunk_dirs, specs)  # the chunks' cells.npz, read once for both answers below
    stats["answer"] = entry_answer(chunk_dirs, first, targets, fractions, specs, headline, batches=batches)
    a = int(sm.params.n_angles)
    sim_targets = dataclasses.replace(targets, confidence=1.0 - (1.0 - targets.confidence) / a)
    stats["answer_sim_level"] = entry_answer(chunk_dirs, first, sim_targets, fractions, specs[:1], headline,
                                           batches=batches)
    stats["answer"]["timing"] = {"cpu_s": sum(float(wfcommon.read_json(d / "summary.json")["timing"]["total_s"] or 0.0)
                                              for d in chunk_dirs)}
    with wfcommon.atomic_output(sm.output.maps) as tmp:
        np.savez_compressed(tmp, wavelengths_nm=np.array(stats["wavelengths_nm"], float), **maps)
    wfcommon.write_text_atomic(sm.output.stats, json.dumps(stats, indent=1))
    head = stats["answer"]["grids"]["polar"]["lobes"][f"{headline:g}"]
    print(json.dumps({q: head[q] for q in ("adm", "mdm") if q in head}, indent=1), file=log)
