"""Doubling the photons (rule stability): the headline max ADM of every entry from the first half
of its batches and from all of them, whether the value moved by less than its interval, and where
the maximum sits (its cell and the lobe's cell count) in both."""

import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
rows = []
for key, half_path, final_path in zip(sm.params.entries, sm.input.half, sm.input.final):
    half, final = wfcommon.read_json(half_path), wfcommon.read_json(final_path)
    lobe_h = half["grids"]["polar"]["lobes"][f"{half['headline']['fraction']:g}"]
    lobe_f = final["grids"]["polar"]["lobes"][f"{final['headline']['fraction']:g}"]
    row = {"entry": key, "photons_half": half["photons"], "photons": final["photons"],
           "lobe_cells_half": lobe_h["n_cells"], "lobe_cells": lobe_f["n_cells"]}
    for q in ("adm", "mdm"):
        if q not in lobe_f:
            continue
        h, f = lobe_h[q], lobe_f[q]
        moved = f["value"] - h["value"]
        row.update({f"{q}_half": h["value"], f"{q}_half_low": h["low"], f"{q}_half_high": h["high"],
                    f"{q}": f["value"], f"{q}_low": f["low"], f"{q}_high": f["high"], f"{q}_status": wfcommon.final_status(f),
                    f"{q}_moved": moved,
                    # where the maximum sits: a different cell in the half often means a cell at the lobe
                    # threshold that only one of the two masks takes in (docs/statistics.md, section 5)
                    f"{q}_half_argmax_theta_o_deg": h["argmax_theta_o_deg"], f"{q}_half_argmax_phi_o_deg": h["argmax_phi_o_deg"],
                    f"{q}_argmax_theta_o_deg": f["argmax_theta_o_deg"], f"{q}_argmax_phi_o_deg": f["argmax_phi_o_deg"],
                    # "less than its interval": the half-photon value lies inside the final interval
                    f"{q}_within": bool(f["low"] <= h["value"] <= f["high"])})
    rows.append(row)
df = pd.DataFrame(rows)
df.to_csv(sm.output.csv, index=False, float_format="%.6g")
same = df[df.photons_half < df.photons]
lines = ["# Doubling the photons", "",
         f"{len(same)} entries: their max ADM from the first half of the batches (half the photons) lies inside "
         f"the final 95 % interval in {int(same.adm_within.sum())} of them "
         f"({int(same[same.adm_status == 'resolved'].adm_within.sum())} of {int((same.adm_status == 'resolved').sum())} resolved).",
         "", "Argmax: the cell (θ_o, φ_o) of the maximum and the lobe's cell count, half → all. The interval is conditional "
         "on the lobe mask, which is chosen from the same noisy f_pol: a cell near the threshold that one mask takes in "
         "and the other does not can carry the maximum (docs/statistics.md, section 5).",
         "", "| entry | photons half → all | max ADM half [95 %] | max ADM all [95 %] | status | inside | argmax half → all | lobe cells |",
         "|---|---|---|---|---|---|---|---|"]
for _, r in df.iterrows():
    lines.append(f"| {r.entry} | {r.photons_half:.3g} → {r.photons:.3g} | {100 * r.adm_half:.2f} [{100 * r.adm_half_low:.2f}, "
                 f"{100 * r.adm_half_high:.2f}] | {100 * r.adm:.2f} [{100 * r.adm_low:.2f}, {100 * r.adm_high:.2f}] "
                 f"| {r.adm_status} | {'yes' if r.adm_within else '**no**'} "
                 f"| {wfcommon.cell_label(r.adm_half_argmax_theta_o_deg, r.adm_half_argmax_phi_o_deg)} → "
                 f"{wfcommon.cell_label(r.adm_argmax_theta_o_deg, r.adm_argmax_phi_o_deg)} "
                 f"| {r.lobe_cells_half} → {r.lobe_cells} |")
wfcommon.write_text_atomic(sm.output.md, "\n".join(lines) + "\n")
with open(sm.log[0], "w") as log:
    print(lines[2], file=log)
