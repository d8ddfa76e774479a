"""The headline interval of one campaign entry from the batches of its chunks (rule estimate)."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.analysis.answer import entry_answer  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
with open(sm.log[0], "w") as log:
    dirs = [Path(p).parent for p in sm.input.summaries]
    targets, cells = wfcommon.campaign_answer_settings(sm.params.targets, sm.params.cells)
    headline = float(sm.params.headline)
    answer = entry_answer(dirs, wfcommon.read_json(sm.input.summaries[0]), targets, [headline], [cells], headline,
                          half=bool(sm.params.half))
    answer["timing"] = {"cpu_s": sum(float(wfcommon.read_json(p)["timing"]["total_s"] or 0.0) for p in sm.input.summaries)}
    wfcommon.write_text_atomic(sm.output[0], json.dumps(answer, indent=1))
    lobe = answer["grids"]["polar"]["lobes"][f"{headline:g}"]
    for q in ("adm", "mdm"):
        if q in lobe:
            e = lobe[q]
            print(f"{q}: {100 * e['value']:.3f}% [{100 * e['low']:.3f}, {100 * e['high']:.3f}] "
                  f"status={e['status']} photons_needed={e['photons_needed']}", file=log)
