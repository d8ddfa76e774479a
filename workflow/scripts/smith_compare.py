"""Brute force (heightfield tracer) vs fast model (position-free Smith layered model) on every
campaign entry (rule smith_compare).

Per entry: the energy split of both (polarised, wavelength mean), max ADM and MDM over the
headline lobe with their simultaneous intervals, where each interval lies against the decision
levels, and the time of each at equal interval width: the half-width ``w`` of an interval
scales as ``1/sqrt(N)``, so the fast model's time for the brute force's half-width is
``t_smith (w_smith / w_brute)^2``.  The brute force's time is the single-worker wall time its chunks record
(``timing.total_s``; it carries the load of the machine it ran on), the fast model's is its CPU
time (``*_wall`` ratios use its wall time instead).  Over all entries: Spearman's rank correlation of max ADM,
with a bootstrap (over entries) percentile interval.
"""

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.stats import spearmanr  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
LEVELS = [float(v) for v in sm.params.levels]
ENERGY_KEYS = ("R_single", "R_multi", "T")
ENERGY_AGREEMENT = 0.01


def energy(split: dict) -> dict:
    """Wavelength means of the polarised energy split; ``T`` = all transmitted orders."""
    pol = split["pol"]
    out = {k: float(np.mean(pol[k])) for k in ("R_single", "R_multi")}
    out["T"] = float(np.mean(pol["T_single"]) + np.mean(pol["T_multi"]))
    return out


def against_levels(e: dict) -> str:
    """Where an interval lies against the levels: ``<1%``, ``1%-5%``, ``>5%``, ``straddles 1%``, or ``open``."""
    if not (np.isfinite(e["low"]) and np.isfinite(e["high"])):
        return "open"
    inside = [lv for lv in LEVELS if e["low"] <= lv <= e["high"]]
    if inside:
        return "straddles " + ", ".join(f"{100 * lv:g}%" for lv in inside)
    over = [lv for lv in LEVELS if e["high"] < lv]  # levels above the whole interval
    under = [lv for lv in LEVELS if e["low"] > lv]  # levels below it
    if not under:
        return f"<{100 * min(over):g}%"
    if not over:
        return f">{100 * max(under):g}%"
    return f"{100 * max(under):g}%-{100 * min(over):g}%"


def half_width(e: dict) -> float:
    return 0.5 * (e["high"] - e["low"])


rows = []
with open(sm.log[0], "w") as log:
    for key, s_path, b_path, m_path in zip(sm.params.entries, sm.input.smith, sm.input.estimates, sm.input.merged):
        fast, brute, merged = wfcommon.read_json(s_path), wfcommon.read_json(b_path), wfcommon.read_json(m_path)
        head = brute["headline"]
        b_lobe = brute["grids"][head["grid"]]["lobes"][f"{head['fraction']:g}"]
        s_lobe = fast["lobe"]
        e_b, e_s = energy(merged["energy"]), energy(fast["energy"])
        row = {"entry": key, "scene": brute["scene"], "theta_deg": brute["theta_deg"], "conductor": brute["conductor"]}
        for k in ENERGY_KEYS:
            row[f"{k}_brute"], row[f"{k}_smith"] = e_b[k], e_s[k]
        row["energy_max_abs_diff"] = max(abs(e_b[k] - e_s[k]) for k in ENERGY_KEYS)
        for q in ("adm", "mdm"):
            if q not in b_lobe:
                continue
            for model, e in (("brute", b_lobe[q]), ("smith", s_lobe[q])):
                row[f"{q}_{model}"], row[f"{q}_{model}_low"], row[f"{q}_{model}_high"] = e["value"], e["low"], e["high"]
                row[f"{q}_{model}_levels"] = against_levels(e)
            row[f"{q}_overlap"] = bool(b_lobe[q]["low"] <= s_lobe[q]["high"] and s_lobe[q]["low"] <= b_lobe[q]["high"])
        w_b, w_s = half_width(b_lobe["adm"]), half_width(s_lobe["adm"])
        row["photons_brute"], row["photons_smith"] = int(brute["photons"]), int(fast["photons"])
        # the campaign's chunks record single-worker wall time (timing.total_s), no CPU time; the
        # fast model records both: its CPU time is the cost on an idle core, its wall time carries
        # the machine's load at the time, as the brute force's does
        row["time_s_brute"] = float(brute["timing"]["cpu_s"])
        row["cpu_s_smith"], row["wall_s_smith"] = float(fast["cpu_s"]), float(fast["wall_s"])
        row["adm_half_width_brute"], row["adm_half_width_smith"] = w_b, w_s
        ok = np.isfinite(w_b) and np.isfinite(w_s) and w_b > 0
        scale = (w_s / w_b) ** 2 if ok else float("nan")
        row["cpu_s_smith_at_brute_width"] = row["cpu_s_smith"] * scale
        row["time_ratio_equal_width"] = row["time_s_brute"] / row["cpu_s_smith_at_brute_width"]
        row["time_ratio_equal_width_wall"] = row["time_s_brute"] / (row["wall_s_smith"] * scale)
        row["per_photon_ratio"] = (row["time_s_brute"] / row["photons_brute"]) / (row["cpu_s_smith"] / row["photons_smith"])
        row["per_photon_ratio_wall"] = ((row["time_s_brute"] / row["photons_brute"])
                                        / (row["wall_s_smith"] / row["photons_smith"]))
        rows.append(row)
        print(key, {k: row[k] for k in ("adm_brute", "adm_smith", "energy_max_abs_diff", "time_ratio_equal_width")}, file=log)

    df = pd.DataFrame(rows)
    finite = df[np.isfinite(df["adm_brute"]) & np.isfinite(df["adm_smith"])]
    n = len(finite)
    rho = float(spearmanr(finite["adm_brute"], finite["adm_smith"]).statistic) if n >= 3 else float("nan")
    rng = np.random.default_rng(20170)
    boots = []
    x, y = finite["adm_brute"].to_numpy(), finite["adm_smith"].to_numpy()
    for _ in range(int(sm.params.bootstrap) if n >= 3 else 0):
        idx = rng.integers(0, n, n)
        if np.unique(x[idx]).size > 1 and np.unique(y[idx]).size > 1:
            boots.append(spearmanr(x[idx], y[idx]).statistic)
    lo, hi = (np.percentile(boots, [2.5, 97.5]) if boots else (float("nan"), float("nan")))
    summary = {
        "entries": len(df), "entries_with_both_adm": n,
        "spearman_adm": {"rho": rho, "bootstrap_95": [float(lo), float(hi)], "resamples": len(boots)},
        "energy_within_0.01": int((df["energy_max_abs_diff"] <= ENERGY_AGREEMENT).sum()),
        "adm_intervals_overlap": int(df["adm_overlap"].sum()),
        "adm_same_side_of_levels": int((df["adm_brute_levels"] == df["adm_smith_levels"]).sum()),
        "median_time_ratio_equal_width": float(np.nanmedian(df["time_ratio_equal_width"])),
        "median_time_ratio_equal_width_wall": float(np.nanmedian(df["time_ratio_equal_width_wall"])),
        "median_per_photon_ratio": float(np.nanmedian(df["per_photon_ratio"])),
        "median_per_photon_ratio_wall": float(np.nanmedian(df["per_photon_ratio_wall"])),
        "time_s_brute_total": float(df["time_s_brute"].sum()), "cpu_s_smith_total": float(df["cpu_s_smith"].sum()),
        "wall_s_smith_total": float(df["wall_s_smith"].sum()),
    }
    print(summary, file=log)
    df.to_csv(sm.output.csv, index=False)
    wfcommon.write_text_atomic(sm.output.json, json.dumps(summary, indent=1))
    cols = ["entry", "R_single_brute", "R_single_smith", "R_multi_brute", "R_multi_smith", "T_brute", "T_smith",
            "adm_brute", "adm_brute_low", "adm_brute_high", "adm_smith", "adm_smith_low", "adm_smith_high",
            "time_s_brute", "cpu_s_smith", "cpu_s_smith_at_brute_width", "time_ratio_equal_width"]
    outside = df[~(df["energy_max_abs_diff"] <= ENERGY_AGREEMENT)]
    energy_note = (f"Energy splits differ by more than {ENERGY_AGREEMENT:g} in {len(outside)} entries: "
                   + ", ".join(f"{e} ({d:.3f})" for e, d in zip(outside["entry"], outside["energy_max_abs_diff"]))
                   + ". docs/smith_model.md section 5 traces the difference (studies/smith_energy_gap.py).\n\n"
                   if len(outside) else "")
    text = (f"Spearman rank correlation of max ADM over {n} entries: {rho:.3f} "
            f"(bootstrap 95 %: [{lo:.3f}, {hi:.3f}])\n\n" + energy_note + json.dumps(summary, indent=1) + "\n\n"
            + df[cols].to_markdown(index=False, floatfmt=".4g") + "\n")
    wfcommon.write_text_atomic(sm.output.md, text)

    quantities = [q for q in ("adm", "mdm") if f"{q}_brute" in df]
    fig, axes = plt.subplots(1, len(quantities), figsize=(5.2 * len(quantities), 4.8), squeeze=False)
    for ax, q in zip(axes[0], quantities):
        d = df[np.isfinite(df[f"{q}_brute"]) & np.isfinite(df[f"{q}_smith"])]
        floor = 1e-4
        for theta, g in d.groupby("theta_deg"):
            xv, yv = np.maximum(g[f"{q}_brute"], floor), np.maximum(g[f"{q}_smith"], floor)
            xerr = [np.clip(xv - np.maximum(g[f"{q}_brute_low"], floor), 0, None), np.clip(g[f"{q}_brute_high"] - xv, 0, None)]
            yerr = [np.clip(yv - np.maximum(g[f"{q}_smith_low"], floor), 0, None), np.clip(g[f"{q}_smith_high"] - yv, 0, None)]
            ax.errorbar(xv, yv, xerr=xerr, yerr=yerr, fmt="o", ms=4, capsize=2, lw=0.8, label=f"θ = {theta:g}°")
        ax.plot([floor, 1], [floor, 1], "k-", lw=0.8)
        for lv in LEVELS:
            ax.axvline(lv, color="grey", ls=":", lw=0.8)
            ax.axhline(lv, color="grey", ls=":", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"max {q.upper()}, heightfield tracer (brute force)")
        ax.set_ylabel(f"max {q.upper()}, Smith model (fast)")
        title = f"max {q.upper()} over the lobe, {len(d)} entries"
        if q == "adm":
            title += f"\nSpearman ρ = {rho:.2f} [{lo:.2f}, {hi:.2f}]"
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    wfcommon.save_figure(fig, sm.output.figure)
