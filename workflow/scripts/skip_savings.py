"""The time the exact skips save across the campaign.

Per scene: the measured speed-up of the exact skips (``skip_cost.py``: same photons, with and
without the skips) applied to the tracing time the campaign actually spent on that scene
(sum over its angles and chunks, from the merged summaries):
``saved = t_campaign * (speedup - 1)``, i.e. what the same campaign would have cost more
without the skips.
"""

import json
from collections import defaultdict
from pathlib import Path

import pandas as pd

sm = snakemake  # noqa: F821  (injected by Snakemake)
campaign_s = defaultdict(float)
for path in sm.input.merged:
    s = json.loads(Path(path).read_text())
    # photon tracing time; runs that predate its record give the tracing wall time (with set-up)
    campaign_s[s["scene"]] += float(s["timing"].get("photon_trace_s") or s["timing"]["trace_s"])
rows = []
for path in sm.input.costs:
    c = json.loads(Path(path).read_text())
    t = campaign_s[c["scene"]]
    rows.append({"scene": c["scene"], "exact_skips": ", ".join(c["skipped"]),
                 "speedup_measured": c["speedup"], "campaign_trace_s": t,
                 "campaign_trace_without_skips_s": t * c["speedup"], "saved_s": t * (c["speedup"] - 1.0)})
df = pd.DataFrame(rows)
total = {"scene": "all", "exact_skips": "", "campaign_trace_s": df.campaign_trace_s.sum(),
         "campaign_trace_without_skips_s": df.campaign_trace_without_skips_s.sum(), "saved_s": df.saved_s.sum()}
total["speedup_measured"] = total["campaign_trace_without_skips_s"] / total["campaign_trace_s"]
df = pd.concat([df, pd.DataFrame([total])], ignore_index=True)
df["saving_fraction"] = df.saved_s / df.campaign_trace_without_skips_s
df.to_csv(sm.output.csv, index=False)
Path(sm.output.md).write_text(
    f"Exact skips: measured speed-up per scene ({sm.params.photons} photons at {sm.params.theta_deg:g} deg, with "
    "and without the skips, same seed, medians of 3 alternating pairs) applied to the campaign's own tracing time (CPU-s, all angles and chunks).\n\n"
    + df.to_markdown(index=False, floatfmt=".3g") + "\n")
