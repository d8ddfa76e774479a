"""The fast model's model-discrepancy margin, measured on held-out simulations (rule fast_margin).

The planner's fast model (the position-free Smith walk) describes the roughness statistics of a
scene, not its heightfield, so its interval bounds the fast model only.  From the campaign's
brute force beside the fast model on every entry (``smith_compare.csv``), an entry's ratio is the
heightfield's value of the headline quantity (max ADM; MDM for a conductor) over the fast model's
95 % upper end (:func:`simcore.pilot.discrepancy_margins`).  Each simulation's margin is the largest
ratio over the *other* simulations' entries: the planner decisions of that simulation use it
(rule planner_scene), so no skip rests on a margin fitted to its own scene.

The held-out check: at every tolerance, the entries where the fast model's upper end times the
held-out margin lies below the tolerance (a fast-model skip) while the heightfield's lower end lies
above it (the skip would be wrong).  Writes ``fast_margin.json`` (``global``, ``held_out``,
per-entry ratios, the check) and ``fast_margin.md``.
"""

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.pilot import discrepancy_margins  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
table = pd.read_csv(sm.input.compare)
quantity = np.where(table["conductor"].astype(bool), "mdm", "adm")
pick = lambda col: np.array([table.at[i, f"{q}_{col}"] for i, q in zip(table.index, quantity)], float)  # noqa: E731
brute, brute_low, fast_high = pick("brute"), pick("brute_low"), pick("smith_high")
margins = discrepancy_margins(table["scene"], brute, fast_high)
held_out = np.array([margins["held_out"][str(s)] for s in table["scene"]])
entries = pd.DataFrame({"entry": table["entry"], "scene": table["scene"], "quantity": quantity, "brute": brute,
                        "brute_low": brute_low, "fast_high": fast_high, "ratio": margins["ratios"],
                        "held_out_margin": held_out})
check = []
for tol in sm.params.tolerances:
    skip = fast_high * held_out < float(tol)
    wrong = skip & (brute_low > float(tol))
    check.append({"tolerance": float(tol), "fast_skips": int(skip.sum()), "wrong": int(wrong.sum()),
                  "wrong_entries": list(entries["entry"][wrong])})
record = {"global": margins["global"], "held_out": margins["held_out"], "check": check,
          "entries": json.loads(entries.to_json(orient="records"))}
wfcommon.write_text_atomic(sm.output.json, json.dumps(record, indent=1))
worst = entries.sort_values("ratio", ascending=False).head(8)
lines = [
    "# The fast model's model-discrepancy margin",
    "",
    "Ratio of an entry = the heightfield's max ADM (MDM for conductors) / the fast model's 95 % upper end "
    "(`smith_compare.csv`). A simulation's margin is the largest ratio over the other simulations' entries; "
    "the planner's fast model skips polarisation only where its upper end times that margin is below the "
    "tolerance, and leaves the rest to the brute-force pilot.",
    "",
    f"Largest ratio over all {len(entries)} entries (`simcore run --tolerance`'s margin is this, rounded up): "
    f"**{margins['global']:.3f}**.",
    "",
    "Held-out check (the fast model's skip on each entry, with its simulation's held-out margin, against the "
    "heightfield's lower end):",
    "",
    pd.DataFrame(check).to_markdown(index=False),
    "",
    "Held-out margin per simulation:",
    "",
    pd.DataFrame({"scene": list(margins["held_out"]), "held_out_margin": list(margins["held_out"].values())})
    .to_markdown(index=False, floatfmt=".3f"),
    "",
    "The largest ratios:",
    "",
    worst.to_markdown(index=False, floatfmt=".4g"),
    "",
]
wfcommon.write_text_atomic(sm.output.md, "\n".join(lines))
