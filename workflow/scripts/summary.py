"""Summary of the campaign: every entry's answer with its interval, the verdict on the paper,
the threshold dependence, what each answer cost, and the trends computed from our intervals.

Definitions (docs/statistics.md):

* an entry = one (simulation, angle); its headline statistic = the max ADM (MDM for conductors)
  over the cells of the 5 % lobe, on the polar analysis cells, with a simultaneous 95 % interval;
* status: ``resolved`` (interval within +-rel_half_width of the value), ``bounded`` (upper end
  below the decision level), ``threshold`` (neither when the photon cap or the last round came,
  and a cell within its noise of the lobe threshold could change the answer: both candidate
  values are reported), ``budget`` (neither, otherwise);
* an entry's cost ``cpu_s`` = the CPU time (``cpu_time``) of every job of the entry, its chunks,
  estimates, merge and difference, from their Snakemake benchmark files;
* a simulation's value = the maximum over its angles, with the interval ``[max low, max high]`` of
  the per-angle intervals at confidence ``1 - 0.05 / A`` (``answer_sim_level``), which hold
  jointly at 95 %;
* verdict on the paper: the paper's printed value stands for the interval of +- half its last
  digit; ``agrees`` when that overlaps our interval, ``lower`` / ``higher`` when our whole interval
  lies below / above it, ``uninformative`` when one of the simulation's angles is unanswered or our
  interval is wider than the paper's value.

Trends (paper §5.4), each judged on intervals: "a > b" is ``yes`` when a's interval lies above b's,
``no`` when below, ``inconclusive`` when they overlap.

* T1 layered >> single layer: the lower end of the median layered maximum >= 2 x the upper end of
  the largest single-layer maximum (``no`` when its upper end is below that, else inconclusive).
* T2 smooth dielectric stacks worst: an all-dielectric stack with every alpha <= 0.1 has the largest
  maximum, its interval above every other simulation's.
* T3 rough layers lower: same materials in the same order, one at least as rough in every layer:
  the smoother has the larger maximum.
* T4 aluminium small: an aluminium simulation has a lower maximum than its twin with another metal.
* T5 differences on the grazing edge of the forward lobe: in >= 75 % of the layered entries whose
  max ADM is resolved, the cell of the max lies in the forward half (|phi_o| < 90 deg) at least as
  far from the normal as the lobe peak.
* T6 single scattering shows no difference: holds *by construction* of the paired estimator (one
  facet event on an unpolarised input gives the same S0 in both modes), so it checks the code, not
  the physics; reported as a consistency check only.
"""

import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

STATUSES, ANSWERED = wfcommon.FINAL_STATUSES, wfcommon.ANSWERED


# ----------------------------------------------------------------------------- tables
def _lobe(stats, fraction, key="answer", grid="polar"):
    return stats[key]["grids"][grid]["lobes"][f"{fraction:g}"]


_status = wfcommon.final_status


def _mask_columns(prefix, e):
    """The interval given the data-chosen lobe, and the candidate values of the true lobe's maximum."""
    return {f"{prefix}_low_given_mask": e.get("low_given_mask"), f"{prefix}_high_given_mask": e.get("high_given_mask"),
            f"{prefix}_value_surely": e.get("value_surely"), f"{prefix}_value_possibly": e.get("value_possibly")}


def layer_signature(raw):
    out = []
    for layer in raw["layers"]:
        r = layer["roughness"]
        alpha = max(r) if isinstance(r, list) else float(r)
        if layer["material"] == "dielectric":
            mat = f"D({layer['ior']:g})"
        elif layer["material"] == "conductor":
            mat = str(layer.get("metal") or f"n={layer.get('n')},k={layer.get('k')}")
        else:
            mat = layer["material"]
        out.append((mat, alpha))
    return out


#: a campaign job's benchmark file -> (its rule, the entry key "scene/theta<t>") (common.smk, entry_benchmarks)
BENCHMARK_PATH = re.compile(r"/benchmarks/(simulate/campaign|estimate|merge/campaign|difference)/([^/]+)/theta([^/]+?)(?:/|\.tsv$)")


def entry_cpu_s(paths) -> dict:
    """``{entry key: CPU-seconds}``: the ``cpu_time`` of every job of each entry (its chunks, estimates,
    merge and difference), summed from their Snakemake benchmark files."""
    out = {}
    for path in paths:
        m = BENCHMARK_PATH.search(str(path))
        if m is None:
            raise ValueError(f"{path}: not a campaign job's benchmark file")
        key = f"{m.group(2)}/theta{m.group(3)}"
        out[key] = out.get(key, 0.0) + float(pd.read_csv(path, sep="\t")["cpu_time"].iloc[0])
    return out


def rounds_taken(rounds, key, final_chunks):
    """The simulation rounds an entry ran in: 1 + the allocations that gave it more chunks."""
    return 1 + sum(1 for r in rounds if key in r and r[key]["next_chunks"] > r[key]["chunks"])


def by_angle_table(stats, paper, headline, thresholds, rounds, cpu_s):
    rows = []
    for s in stats:
        a = s["answer"]
        head = _lobe(s, headline)
        sim_no = int(str(s["scene"]).lstrip("sim") or 0) if str(s["scene"]).startswith("sim") else s["scene"]
        p = paper[(paper.sim == s["scene"]) & (paper.theta_deg == s["theta_deg"])]
        row = {"sim": sim_no, "theta_deg": s["theta_deg"],
               "max_adm": head["adm"]["value"], "adm_low": head["adm"]["low"], "adm_high": head["adm"]["high"],
               "adm_status": _status(head["adm"])}
        if a["conductor"]:
            row.update(max_mdm=head["mdm"]["value"], mdm_low=head["mdm"]["low"], mdm_high=head["mdm"]["high"],
                       mdm_status=_status(head["mdm"]))
        else:
            row.update(max_mdm=np.nan, mdm_low=np.nan, mdm_high=np.nan, mdm_status="")
        row.update(_mask_columns("adm", head["adm"]))
        row.update(_mask_columns("mdm", head["mdm"]) if a["conductor"] else _mask_columns("mdm", {}))
        row.update(cells_surely=head.get("cells_surely"), cells_possibly=head.get("cells_possibly"))
        key = f"{s['scene']}/theta{s.get('theta_label', wfcommon.theta_label(s['theta_deg']))}"
        row.update(photons=a["photons"], cpu_s=cpu_s[key],
                   paper_adm=float(p.paper_max_adm.iloc[0]) if len(p) else np.nan,
                   paper_mdm=float(p.paper_max_mdm.iloc[0]) if len(p) else np.nan)
        # beyond the columns: where the maximum sits, cost detail, other thresholds and grids
        row.update(scene=s["scene"], layers=" / ".join(a["layers"]), conductor=a["conductor"], chunks=a["chunks"],
                   batches=a["n_batches"], rounds=rounds_taken(rounds, key, a["chunks"]),
                   n_cells=head["n_cells"], argmax_theta_o=head["adm"]["argmax_theta_o_deg"],
                   argmax_phi_o=head["adm"]["argmax_phi_o_deg"], peak_theta_o=s["peak"]["theta_o_deg"],
                   single_scatter_max_dm=s.get("single_scatter_max_dm"))
        for t in thresholds:
            e = _lobe(s, t)["adm"]
            row.update({f"adm_{100 * t:g}pct": e["value"], f"adm_{100 * t:g}pct_low": e["low"],
                        f"adm_{100 * t:g}pct_high": e["high"]})
        for g in a["grids"]:
            if g == "polar":
                continue
            e = a["grids"][g]["lobes"][f"{headline:g}"]
            row.update({f"adm_{g}": e["adm"]["value"], f"adm_{g}_low": e["adm"]["low"], f"adm_{g}_high": e["adm"]["high"],
                        f"adm_{g}_status": _status(e["adm"]), f"adm_{g}_argmax_edge": e["adm"]["argmax_edge"]})
        rows.append(row)
    return pd.DataFrame(rows).sort_values(["sim", "theta_deg"]).reset_index(drop=True)


def sim_level(stats, fraction, quantity):
    """Per simulation: max over its angles with the jointly valid interval (module docstring)."""
    out = {}
    for s in stats:
        lobe = _lobe(s, fraction, "answer_sim_level")
        if quantity not in lobe:
            continue
        e = lobe[quantity]
        cur = out.setdefault(s["scene"], {"value": -np.inf, "low": -np.inf, "high": -np.inf, "theta_deg": None,
                                          "answered": True})
        cur["answered"] &= _status(_lobe(s, fraction)[quantity]) in ANSWERED  # the angle's own answer
        if e["value"] > cur["value"]:
            cur["value"], cur["theta_deg"] = e["value"], s["theta_deg"]
        cur["low"] = max(cur["low"], e["low"])
        cur["high"] = max(cur["high"], e["high"])
    return out


def read_paper(path) -> pd.DataFrame:
    """reference_data/paper_table34.csv with each printed value as the interval it stands for:
    ``paper_max_adm`` (a fraction) and ``paper_adm_lo`` / ``paper_adm_hi`` = the value -+ half a unit
    of its last printed digit (0.23 -> [0.225, 0.235]; 0.008 -> [0.0075, 0.0085]); likewise MDM."""
    raw = pd.read_csv(path, dtype={"paper_max_adm": str, "paper_max_mdm": str})
    for q in ("adm", "mdm"):
        text = raw[f"paper_max_{q}"]
        value = pd.to_numeric(text, errors="coerce")
        half = text.map(lambda t: 0.5 * 10.0 ** -len(t.split(".")[1]) if isinstance(t, str) and "." in t else
                        (0.5 if isinstance(t, str) and t.strip() else np.nan))
        raw[f"paper_max_{q}"], raw[f"paper_{q}_lo"], raw[f"paper_{q}_hi"] = value, value - half, value + half
    return raw


VERDICTS = ("agrees", "lower", "higher", "uninformative")


def verdict(paper_lo, paper_hi, low, high, answered=True):
    """Ours against the paper's printed value, taken as ``[paper_lo, paper_hi]`` (:func:`read_paper`):
    ``higher`` / ``lower`` when our interval lies wholly above / below it, ``agrees`` when the two
    overlap; ``uninformative`` when one of our angles is unanswered (``threshold``, ``budget``) or
    our interval is wider than the paper's value; ``""`` without a paper value."""
    if not (np.isfinite(paper_lo) and np.isfinite(paper_hi)) or not np.isfinite(low):
        return ""
    if not answered or high - low > 0.5 * (paper_lo + paper_hi):
        return "uninformative"
    if low > paper_hi:
        return "higher"
    if high < paper_lo:
        return "lower"
    return "agrees"


def verdict_table(stats, paper, thresholds, scenes):
    """Per simulation: the paper's max ADM/MDM and ours at each threshold, and the verdict."""
    rows = []
    for sim in sorted(scenes):
        p = paper[(paper.sim == sim) & paper.theta_deg.isna()]
        row = {"sim": sim}
        for q in ("adm", "mdm"):
            for key, col in ((f"paper_{q}", f"paper_max_{q}"), (f"paper_{q}_lo", f"paper_{q}_lo"), (f"paper_{q}_hi", f"paper_{q}_hi")):
                row[key] = float(p[col].iloc[0]) if len(p) else np.nan
        for q in ("adm", "mdm"):
            for t in thresholds:
                v = sim_level(stats, t, q).get(sim)
                tag = f"{q}_{100 * t:g}pct"
                if v is None:
                    row.update({tag: np.nan, f"{tag}_low": np.nan, f"{tag}_high": np.nan, f"{tag}_verdict": ""})
                    continue
                row.update({tag: v["value"], f"{tag}_low": v["low"], f"{tag}_high": v["high"],
                            f"{tag}_verdict": verdict(row[f"paper_{q}_lo"], row[f"paper_{q}_hi"], v["low"], v["high"],
                                                      v["answered"]),
                            f"{tag}_theta": v["theta_deg"]})
        rows.append(row)
    return pd.DataFrame(rows)


# ----------------------------------------------------------------------------- trends
def _greater(a, b):
    """Verdict of "a > b" from two intervals ``(value, low, high)``."""
    if a[1] > b[2]:
        return "yes"
    if a[2] < b[1]:
        return "no"
    return "inconclusive"


def _combine(verdicts):
    if not verdicts:
        return None
    decided = [v for v in verdicts if v != "inconclusive"]
    if not decided:
        return "inconclusive"
    return "no" if "no" in decided else "yes"


def trends(verdict_df, angle_df, scenes, headline):
    tag = f"adm_{100 * headline:g}pct"
    iv = {r.sim: (r[tag], r[f"{tag}_low"], r[f"{tag}_high"]) for _, r in verdict_df.iterrows() if np.isfinite(r[tag])}
    sig = {sim: layer_signature(raw) for sim, raw in scenes.items()}
    out = []

    def add(name, claim, criterion, value, holds, detail):
        out.append({"trend": name, "claim": claim, "criterion": criterion, "value": value,
                    "holds": holds if holds is not None else "n/a", "detail": detail})

    def fmt(s):
        v, lo, hi = iv[s]
        return f"{s} {100 * v:.2f}% [{100 * lo:.2f}, {100 * hi:.2f}]"

    single = [s for s in iv if len(sig[s]) == 1]
    layered = [s for s in iv if len(sig[s]) > 1]
    if single and layered:
        med = sorted(layered, key=lambda s: iv[s][0])[len(layered) // 2]
        top_single = max(single, key=lambda s: iv[s][2])
        ratio = iv[med][0] / max(iv[top_single][0], 1e-12)
        holds = "yes" if iv[med][1] >= 2 * iv[top_single][2] else ("no" if iv[med][2] < 2 * iv[top_single][1] else "inconclusive")
        add("T1", "layered >> single layer", "median layered max ADM >= 2 x largest single-layer max ADM (by intervals)",
            ratio, holds, f"median layered: {fmt(med)}; largest single: {fmt(top_single)}")
    else:
        add("T1", "layered >> single layer", "needs single- and multi-layer sims", np.nan, None, "not computable")

    smooth_d = [s for s in iv if len(sig[s]) > 1 and all(m.startswith("D(") and a <= 0.1 for m, a in sig[s])]
    if smooth_d and len(iv) > len(smooth_d):
        top = max(iv, key=lambda s: iv[s][0])
        others = [_greater(iv[top], iv[s]) for s in iv if s != top]
        holds = "no" if top not in smooth_d else ("yes" if all(v == "yes" for v in others) else "inconclusive")
        add("T2", "smooth dielectric stacks (near Brewster) worst",
            "the largest max ADM is an all-dielectric stack with alpha <= 0.1, its interval above all others",
            iv[top][0], holds, f"largest: {fmt(top)}; smooth dielectric stacks: {', '.join(smooth_d)}; "
            f"above {others.count('yes')} of {len(others)} others")
    else:
        add("T2", "smooth dielectric stacks (near Brewster) worst", "needs a smooth dielectric stack and another sim",
            np.nan, None, "not computable")

    def pairs_of(match):
        verdicts, text = [], []
        for a in iv:
            for b in iv:
                if a != b and len(sig[a]) == len(sig[b]) and match(sig[a], sig[b]):
                    v = _greater(iv[a], iv[b])
                    verdicts.append(v)
                    text.append(f"{a}>{b}: {v}")
        return verdicts, text

    def smoother(sa, sb):
        if [m for m, _ in sa] != [m for m, _ in sb]:
            return False
        ra, rb = [x for _, x in sa], [x for _, x in sb]
        return all(x <= y for x, y in zip(ra, rb)) and any(x < y for x, y in zip(ra, rb))

    v, t = pairs_of(smoother)
    add("T3", "rough layers lower", "for every same-material pair, the smoother sim has the larger max ADM",
        v.count("yes") / len(v) if v else np.nan, _combine(v), "; ".join(t) or "no pairs")

    def al_twin(sa, sb):
        diff = [(x, y) for x, y in zip(sa, sb) if x != y]
        return len(diff) == 1 and diff[0][1][0] == "aluminium" and diff[0][0][0] in ("gold", "copper", "silver") \
            and diff[0][0][1] == diff[0][1][1]

    v, t = pairs_of(al_twin)
    add("T4", "aluminium (low eta/k) small", "every aluminium sim has a lower max ADM than its twin with another metal",
        v.count("yes") / len(v) if v else np.nan, _combine(v), "; ".join(t) or "no pairs")

    lay = angle_df[angle_df.scene.isin(layered) & (angle_df.adm_status == "resolved")]
    if len(lay):
        phi = ((lay.argmax_phi_o + 180) % 360) - 180
        edge = (phi.abs() < 90) & (lay.argmax_theta_o >= lay.peak_theta_o)
        frac = float(edge.mean())
        add("T5", "differences at the grazing edge of the forward lobe",
            ">= 75% of resolved layered entries: the max ADM cell forward, beyond the lobe peak",
            frac, "yes" if frac >= 0.75 else "no", f"forward grazing edge in {int(edge.sum())}/{len(lay)}")
    else:
        add("T5", "differences at the grazing edge of the forward lobe", "needs resolved layered entries", np.nan,
            "inconclusive", "none")

    ss = angle_df.single_scatter_max_dm.dropna()
    if len(ss):
        add("T6", "single scattering only: zero difference (by construction)",
            "max single-scattering DM < 1e-4: a consistency check of the paired estimator, not evidence",
            float(ss.max()), "yes" if ss.max() < 1e-4 else "no", f"{len(ss)} entries")
    return pd.DataFrame(out)


# ----------------------------------------------------------------------------- text
def pct(x):
    return "" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{100 * x:.2f}%"


def ivs(v, lo, hi):
    if v is None or not np.isfinite(v):
        return ""
    return f"{100 * v:.2f} [{100 * lo:.2f}, {100 * hi:.2f}]"


def status_counts(angle_df):
    adm = angle_df.adm_status.value_counts().to_dict()
    cond = angle_df[angle_df.mdm_status != ""]
    mdm = cond.mdm_status.value_counts().to_dict()
    both = angle_df.apply(lambda r: r.adm_status in ANSWERED and r.mdm_status in ANSWERED + ("",), axis=1)
    return {"adm": {s: int(adm.get(s, 0)) for s in STATUSES}, "mdm": {s: int(mdm.get(s, 0)) for s in STATUSES},
            "entries": int(len(angle_df)), "answered": int(both.sum())}


def markdown(angle_df, verdict_df, trend_df, counts, preset, headline, thresholds, cells, targets):
    L = [f"# Does ignoring polarisation matter? (preset `{preset}`, lobe threshold {100 * headline:g} %)", "",
         f"Every number is a max over the lobe cells with its simultaneous 95 % interval [low, high] in %, "
         "from the independent batches of the entry's chunks (docs/statistics.md). Analysis cells: "
         f"{cells.get('dtheta_deg', 5):g}° bands in θ_o × sectors of the same arc in φ_o; bands narrower than "
         f"{cells.get('min_band_width_px', 2):g} sensor pixels at the horizon form one grazing band, treated as its own "
         "cells, so no sliver cell at the disk edge exists.", "",
         f"**{counts['answered']} of {counts['entries']} entries answered** (ADM and, for conductors, MDM resolved or bounded). "
         f"ADM: {counts['adm']['resolved']} resolved, {counts['adm']['bounded']} bounded, {counts['adm']['threshold']} threshold, "
         f"{counts['adm']['budget']} budget. MDM (conductors): {counts['mdm']['resolved']} resolved, {counts['mdm']['bounded']} bounded, "
         f"{counts['mdm']['threshold']} threshold, {counts['mdm']['budget']} budget. "
         f"resolved = interval within ±{100 * targets['rel_half_width']:g} % of the value; bounded = upper end "
         f"< {100 * targets['decision_level']:g} %; threshold = the photon cap or the last round came first while a cell within "
         "its noise of the lobe threshold could change the answer; budget = the photon cap or the last round came first.", "",
         "## Verdict on the paper (Tables 3-4)", "",
         "Ours = max over the simulation's angles, interval valid jointly over them. The paper's printed value stands for "
         "± half its last digit. agrees = that overlaps our interval; lower / higher = our whole interval lies below / above "
         "it; uninformative = one of our angles is unanswered (threshold, budget) or our interval is wider than the paper's "
         "value.", ""]
    head = "| sim | paper ADM | " + " | ".join(f"ADM {100 * t:g} %" for t in thresholds) + " | paper MDM | " + \
        " | ".join(f"MDM {100 * t:g} %" for t in thresholds) + " |"
    L += [head, "|" + "---|" * (3 + 2 * len(thresholds))]
    for _, r in verdict_df.iterrows():
        cells_adm = [f"{ivs(r[f'adm_{100 * t:g}pct'], r[f'adm_{100 * t:g}pct_low'], r[f'adm_{100 * t:g}pct_high'])} "
                     f"{r[f'adm_{100 * t:g}pct_verdict']}" for t in thresholds]
        cells_mdm = [f"{ivs(r[f'mdm_{100 * t:g}pct'], r[f'mdm_{100 * t:g}pct_low'], r[f'mdm_{100 * t:g}pct_high'])} "
                     f"{r[f'mdm_{100 * t:g}pct_verdict']}".strip() for t in thresholds]
        L.append(f"| {r.sim} | {pct(r.paper_adm)} | " + " | ".join(cells_adm) + f" | {pct(r.paper_mdm)} | " + " | ".join(cells_mdm) + " |")
    L += ["", "## Every entry", "",
          "| sim | θ | max ADM [95 %] | status | max MDM [95 %] | status | photons | CPU s | rounds | argmax θ_o, φ_o | paper ADM / MDM |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in angle_df.iterrows():
        paper = f"{pct(r.paper_adm)} / {pct(r.paper_mdm)}" if np.isfinite(r.paper_adm) else ""
        L.append(f"| {r.scene} | {r.theta_deg:g} | {ivs(r.max_adm, r.adm_low, r.adm_high)} | {r.adm_status} "
                 f"| {ivs(r.max_mdm, r.mdm_low, r.mdm_high)} | {r.mdm_status} | {r.photons:.3g} | {r.cpu_s:.0f} | {r.rounds} "
                 f"| {wfcommon.cell_label(r.argmax_theta_o, r.argmax_phi_o)} | {paper} |")
    grids = [c[len("adm_"):-len("_status")] for c in angle_df.columns if c.startswith("adm_") and c.endswith("_status")
             and c != "adm_status" and not c.startswith("adm_status")]
    if grids:
        tally = "; ".join(f"{g}: {int(angle_df[f'adm_{g}_status'].isin(ANSWERED).sum())}" for g in grids)
        L += ["", "## Cell geometry (headline threshold)", "",
              "The same entries on other cells: `polarN` = polar cells of N° bands; `gN` = the Cartesian N x N grid of the "
              "projected disk (its edge cells are slivers; † = the maximum sits in such an edge cell). ADM answered "
              f"(resolved or bounded) on each: polar (headline): {int(angle_df.adm_status.isin(ANSWERED).sum())}; {tally}.", "",
              "| sim | θ | polar | " + " | ".join(grids) + " |", "|---|---|---|" + "---|" * len(grids)]
        for _, r in angle_df.iterrows():
            other = " | ".join(f"{ivs(r[f'adm_{g}'], r[f'adm_{g}_low'], r[f'adm_{g}_high'])}{' †' if r[f'adm_{g}_argmax_edge'] else ''}"
                               for g in grids)
            L.append(f"| {r.scene} | {r.theta_deg:g} | {ivs(r.max_adm, r.adm_low, r.adm_high)} | {other} |")
    L += ["", "## Trends (paper §5.4), judged on intervals", "", "| trend | claim | criterion | value | holds | detail |",
          "|---|---|---|---|---|---|"]
    for _, r in trend_df.iterrows():
        v = "" if pd.isna(r.value) else f"{r.value:.3g}"
        L.append(f"| {r.trend} | {r.claim} | {r.criterion} | {v} | {r.holds} | {r.detail} |")
    return "\n".join(L) + "\n"


# ----------------------------------------------------------------------------- figures
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_verdict(verdict_df, headline, path):
    plt = _plt()
    tag = f"adm_{100 * headline:g}pct"
    fig, ax = plt.subplots(figsize=(11, 4))
    x = np.arange(len(verdict_df))
    v = 100 * verdict_df[tag]
    err = np.vstack([v - 100 * verdict_df[f"{tag}_low"], 100 * verdict_df[f"{tag}_high"] - v])
    ax.errorbar(x - 0.1, v, yerr=err, fmt="o", capsize=3, label="ours: max ADM, 95 % interval")
    ax.plot(x + 0.1, 100 * verdict_df.paper_adm, "s", color="tab:orange", label="paper: max ADM")
    mtag = f"mdm_{100 * headline:g}pct"
    if verdict_df[mtag].notna().any():
        mv = 100 * verdict_df[mtag]
        merr = np.vstack([mv - 100 * verdict_df[f"{mtag}_low"], 100 * verdict_df[f"{mtag}_high"] - mv])
        ax.errorbar(x + 0.25, mv, yerr=merr, fmt="v", color="tab:red", capsize=3, label="ours: max MDM")
        ax.plot(x + 0.35, 100 * verdict_df.paper_mdm, "^", color="tab:purple", label="paper: max MDM")
    ax.set_xticks(x)
    ax.set_xticklabels(verdict_df.sim, rotation=45)
    ax.set_ylabel("difference magnitude [%]")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    wfcommon.save_figure(fig, path)


def figure_thresholds(stats, fractions, path):
    """Max ADM against the lobe threshold, per simulation (max over angles, joint intervals)."""
    plt = _plt()
    sims = sorted({s["scene"] for s in stats})
    ncol = 4
    nrow = int(np.ceil(len(sims) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.4 * nrow), squeeze=False, sharex=True)
    curves = {f: sim_level(stats, f, "adm") for f in fractions}
    for ax, sim in zip(axes.ravel(), sims):
        v = np.array([curves[f][sim]["value"] for f in fractions])
        lo = np.array([curves[f][sim]["low"] for f in fractions])
        hi = np.array([curves[f][sim]["high"] for f in fractions])
        x = 100 * np.asarray(fractions)
        ax.fill_between(x, 100 * lo, 100 * np.minimum(hi, 1.0), alpha=0.3)
        ax.plot(x, 100 * v, "o-", ms=3)
        ax.set_xscale("log")
        ax.set_title(sim, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(sims):]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("lobe threshold [% of peak]")
    for ax in axes[:, 0]:
        ax.set_ylabel("max ADM [%]")
    fig.tight_layout()
    wfcommon.save_figure(fig, path)


def figure_cost(angle_df, path):
    """What each answer cost: CPU-seconds against the achieved relative interval half-width."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    half = (angle_df.adm_high - angle_df.adm_low) / 2.0
    colours = {"resolved": "tab:green", "bounded": "tab:blue", "threshold": "tab:orange", "budget": "tab:red"}
    for status, c in colours.items():
        sel = angle_df.adm_status == status
        if sel.any():
            axes[0].scatter(angle_df.cpu_s[sel], 100 * half[sel], c=c, label=f"{status} ({int(sel.sum())})", s=18)
            rel = half[sel] / angle_df.max_adm[sel].where(angle_df.max_adm[sel] > 0)
            axes[1].scatter(angle_df.photons[sel], rel, c=c, s=18, label=status)
    axes[0].set_xscale("log")
    axes[0].set_yscale("log")
    axes[0].set_xlabel("CPU-seconds of the entry")
    axes[0].set_ylabel("half-width of the max-ADM interval [% points]")
    axes[0].legend(fontsize=8)
    n = np.geomspace(max(angle_df.photons.min(), 1), angle_df.photons.max() * 1.5, 20)
    axes[1].plot(n, 0.2 * np.ones_like(n), "k:", lw=1, label="resolved target (±20 %)")
    axes[1].set_xscale("log")
    axes[1].set_yscale("log")
    axes[1].set_xlabel("photons of the entry")
    axes[1].set_ylabel("half-width / value")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    wfcommon.save_figure(fig, path)


if "snakemake" in globals():
    sm = snakemake  # noqa: F821  (injected by Snakemake)
    with open(sm.log[0], "w") as log:
        stats = [wfcommon.read_json(p) for p in sm.input.stats]
        rounds = [wfcommon.read_json(p) for p in sm.input.rounds]
        paper = read_paper(sm.input.paper)
        scenes = {Path(p).stem: wfcommon.read_scene_yaml(p) for p in sm.input.scenes}
        headline = float(sm.params.headline)
        thresholds = [float(t) for t in sm.params.thresholds]
        angle_df = by_angle_table(stats, paper, headline, thresholds, rounds, entry_cpu_s(sm.input.benchmarks))
        verdict_df = verdict_table(stats, paper, thresholds, scenes)
        trend_df = trends(verdict_df, angle_df, scenes, headline)
        counts = status_counts(angle_df)
        angle_df.to_csv(sm.output.by_angle, index=False, float_format="%.6g")
        verdict_df.to_csv(sm.output.verdict, index=False, float_format="%.6g")
        trend_df.to_csv(sm.output.trends, index=False, float_format="%.6g")
        wfcommon.write_text_atomic(sm.output.counts, json.dumps(counts, indent=1))
        wfcommon.write_text_atomic(sm.output.md, markdown(angle_df, verdict_df, trend_df, counts, sm.params.preset, headline,
                                                          thresholds, sm.params.cells, sm.params.targets))
        figure_verdict(verdict_df, headline, sm.output.figure)
        figure_thresholds(stats, [float(f) for f in sm.params.curve_thresholds], sm.output.thresholds)
        figure_cost(angle_df, sm.output.cost)
        print(json.dumps(counts), file=log)
        print(trend_df.to_string(), file=log)
