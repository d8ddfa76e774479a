"""The headline interval of one campaign entry from the batches of its chunks, and the same from the
first half of its batches (rule estimate)."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.analysis.answer import binned_batches, entry_answer  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
with open(sm.log[0], "w") as log:
    dirs = [Path(p).parent for p in sm.input.summaries]
    targets, cells = wfcommon.campaign_answer_settings(sm.params.targets, sm.params.cells, adaptive=True)
    headline = float(sm.params.headline)
    summaries = [wfcommon.read_json(p) for p in sm.input.summaries]
    batches = binned_batches(dirs, [cells])  # the chunks' cells.npz, read once for the estimate and its half
    cpu_s = sum(float(s["timing"]["total_s"] or 0.0) for s in summaries)
    features = wfcommon.chunk_features(summaries)  # for the allocation's cost model
    for path, half in ((sm.output.full, False), (sm.output.half, True)):
        answer = entry_answer(dirs, summaries[0], targets, [headline], [cells], headline, half=half, batches=batches)
        answer["timing"] = {"cpu_s": cpu_s / 2 if half else cpu_s}
        answer["chunk_features"] = features
        wfcommon.write_text_atomic(path, json.dumps(answer, indent=1))
        lobe = answer["grids"]["polar"]["lobes"][f"{headline:g}"]
        for q in ("adm", "mdm"):
            if q in lobe:
                e = lobe[q]
                print(f"{'half ' if half else ''}{q}: {100 * e['value']:.3f}% [{100 * e['low']:.3f}, {100 * e['high']:.3f}] "
                      f"status={e['status']} photons_needed={e['photons_needed']}", file=log)
