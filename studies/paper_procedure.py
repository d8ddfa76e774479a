"""Does the paper's own procedure reproduce its Tables 3-4? (writes a table; not a test)

    python studies/paper_procedure.py --results results [--chunks 1,10] [--md reports/paper_procedure.md]

The paper reads its maxima off one sensor image per entry: the largest per-pixel ADM (MDM) over the
pixels whose f_pol is at least 5 % of the image's maximum, with no interval. This script does the
same on the chunks a campaign has traced (``RESULTS/runs/campaign/<sim>/theta<t>/chunk<c>``, 2^20
photons each; it traces nothing): for each count K of ``--chunks`` it merges an entry's first K
chunks (simcore/analysis/merge.py) and takes the per-pixel maximum over the 5 % lobe of the 256^2
image (simcore/analysis/difference.py at the sensor's own resolution), the lobe on f_pol and, beside
it, on the projected image f_pol cos(theta_o). An entry with fewer than K chunks gets no value at K; a simulation's
maximum is over its angles that have K chunks.
Per simulation the maximum over its angles sits beside the paper's value and the campaign's own
headline interval (``RESULTS/summary/summary_by_angle.csv``, the max over analysis cells of the true
lobe), so the table shows what the procedure gives and how it moves with the photons: a per-pixel
maximum of noisy ratios grows with the noise, and shrinks towards the cell answer as the photons grow.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "workflow" / "scripts"))
sys.path.insert(0, str(ROOT / "studies"))
import wfcommon  # noqa: E402
from record import command_line, git_commit  # noqa: E402

from simcore.analysis.difference import analyse_run  # noqa: E402
from simcore.analysis.merge import merge_runs  # noqa: E402

HEADLINE = 0.05


def pixel_maxima(chunk_dirs) -> dict:
    """The paper's statistic of the merged chunks: per-pixel max ADM/MDM over the 5 % lobe."""
    with tempfile.TemporaryDirectory() as tmp:
        if len(chunk_dirs) == 1:
            merged = chunk_dirs[0]
        else:
            merged = Path(tmp) / "merged"
            merge_runs(chunk_dirs, merged)
        res = wfcommon.read_json(Path(chunk_dirs[0]) / "summary.json")["sensor"]["resolution"]
        stats = analyse_run(merged, int(res), thresholds=(HEADLINE,))[0]
    t, p = stats["thresholds"][f"{HEADLINE:g}"], stats["thresholds_projected"][f"{HEADLINE:g}"]
    return {"adm": t["max_adm"], "mdm": t["max_mdm"], "adm_proj": p["max_adm"], "mdm_proj": p["max_mdm"]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=str(ROOT / "results"), help="a campaign's outdir (default preset)")
    ap.add_argument("--chunks", default="1,10", help="chunk counts K (2^20 photons each)")
    ap.add_argument("--md", default=None)
    args = ap.parse_args(argv)
    results = Path(args.results)
    counts = [int(k) for k in args.chunks.split(",")]
    campaign = pd.read_csv(results / "summary" / "summary_by_angle.csv")
    paper = pd.read_csv(wfcommon.PAPER_TABLE)
    rows = []
    for _, e in campaign.iterrows():
        sim, theta = f"sim{int(e.sim):02d}", wfcommon.theta_label(e.theta_deg)
        base = results / "runs" / "campaign" / sim / f"theta{theta}"
        have = sorted(int(p.name[5:]) for p in base.glob("chunk*") if (p / "summary.json").exists())
        row = {"sim": sim, "theta_deg": float(e.theta_deg), "conductor": bool(e.conductor)}
        for k in counts:
            if len(have) >= k and have[:k] == list(range(k)):
                row.update({f"{q}_k{k}": v for q, v in pixel_maxima([base / f"chunk{c}" for c in range(k)]).items()})
        rows.append(row)
        print(sim, theta, {k: v for k, v in row.items() if k.startswith("adm")}, flush=True)
    df = pd.DataFrame(rows)
    first = next((results / "runs" / "campaign").glob("*/theta*/chunk0/summary.json"))
    photons_text = f"{int(wfcommon.read_json(first)['photons']):,}".replace(",", " ")

    def pct(v):
        return "" if v is None or pd.isna(v) else f"{100 * v:.2f}"

    lines = ["# The paper's own procedure: per-pixel maxima over the 5 % lobe of one sensor image", "",
             f"Commit {git_commit(__file__)}; `{command_line(sys.argv if argv is None else [__file__, *argv])}`; "
             f"chunks read from `{results}`.", "",
             "Per simulation, the maximum over its angles of the per-pixel max ADM (MDM) over the pixels with f_pol "
             "at least 5 % of the image's maximum, from one 256² image of K campaign chunks "
             f"(K × {photons_text} photons), "
             "no interval: the lobe on f_pol, and [in brackets] on the projected image f_pol cos θ_o. Beside it the "
             "paper's value and the campaign's headline (max over the analysis cells of the true 5 % lobe; the max "
             "over the angles, with the max of the angles' 95 % interval ends). Where some angles lack K chunks, the maximum is over the others (their count is given). Values in %.", "",
             "| sim | paper ADM | " + " | ".join(f"pixel ADM, K={k}" for k in counts) + " | campaign ADM | paper MDM | "
             + " | ".join(f"pixel MDM, K={k}" for k in counts) + " | campaign MDM |",
             "|---|---|" + "---|" * len(counts) + "---|---|" + "---|" * len(counts) + "---|"]
    for sim, g in df.groupby("sim"):
        p = paper[paper.sim == sim]
        c = campaign[campaign.sim == int(sim[3:])]

        def sim_max(col):  # over the angles with K chunks
            return g[col].max() if col in g and g[col].notna().any() else None

        def angles(k):  # "(a of n angles)" when some angles lack K chunks
            have = int(g[f"adm_k{k}"].notna().sum()) if f"adm_k{k}" in g else 0
            return "" if have == len(g) else f" ({have} of {len(g)} angles)"

        def cell(q):  # the max over the angles, with the max of the per-angle interval ends
            if not c[f"max_{q}"].notna().any():
                return ""
            return f"{pct(c[f'max_{q}'].max())} [{pct(c[f'{q}_low'].max())}, {pct(c[f'{q}_high'].max())}]"

        adm = [f"{pct(sim_max(f'adm_k{k}'))} [{pct(sim_max(f'adm_proj_k{k}'))}]{angles(k)}" if sim_max(f"adm_k{k}") is not None
               else "" for k in counts]
        cond = bool(g.conductor.any())
        mdm = [f"{pct(sim_max(f'mdm_k{k}'))} [{pct(sim_max(f'mdm_proj_k{k}'))}]{angles(k)}" if cond and sim_max(f"mdm_k{k}") is not None
               else "" for k in counts]
        paper_adm = pct(p.paper_max_adm.iloc[0]) if len(p) else ""
        paper_mdm = pct(p.paper_max_mdm.iloc[0]) if len(p) and cond else ""
        lines.append(f"| {sim} | {paper_adm} | " + " | ".join(adm) + f" | {cell('adm')} | {paper_mdm} | " + " | ".join(mdm)
                     + f" | {cell('mdm') if cond else ''} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.md:
        wfcommon.write_text_atomic(args.md, text)


if __name__ == "__main__":
    main()
