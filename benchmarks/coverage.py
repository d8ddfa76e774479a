"""Do the campaign's intervals cover what changes between independent runs? (prints a table; not a test)

    python benchmarks/coverage.py [--runs 40] [--realisations 8] [--reference-chunks 2] [--cores 2]
        [--work results/coverage] [--md reports/coverage.md] [--csv reports/coverage.csv]

Every replicate is the real pipeline: ``snakemake`` on the default preset with its own master seed
(``--config seed=N``, so its own photons and its own surface realisation of every scene) runs round 1
of the chosen entries, the campaign's estimate of each (``estimates/<sim>/theta<t>/chunks1.json``:
the headline max ADM over the true 5 % lobe, its 95 % interval, the confidence spent over the
campaign's looks) exactly as the whole campaign computes it (an entry's chunks and answer never
depend on the entries run with it). Replicate ``N`` uses master seed ``N``.

The reference of an entry is the estimand itself, the max ADM (MDM) over the cells whose f_pol is
at least 5 % of the peak, of the surface statistics the scene names: the pooled batches of
``--realisations`` independent surface realisations (master seeds 1000001, 1000002, ...) with
``--reference-chunks`` campaign chunks each, at least 16 times a replicate's photons. Its own
standard error comes from the jackknife over the realisations (leave one realisation out).

Each entry belongs to a regime (docs/statistics.md section 9). Per regime the table gives the
runs, how many intervals contain the reference (the empirical coverage, with its 95 %
Clopper-Pearson interval), the same for the interval given the data-chosen mask (the campaign's
interval before the lobe's own uncertainty was included), and every status with how often it was
wrong: ``resolved`` when its interval misses the reference, ``bounded`` when the reference lies at
or above the decision level. Target: coverage >= 0.90 with a Clopper-Pearson interval that reaches
0.95, and no wrong ``bounded``.

Runs are resumable: a replicate whose estimates exist is not rerun (Snakemake), and each
replicate's heightfield cache is removed after it (new realisations are never reused).
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from scipy.stats import beta

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "workflow" / "scripts"))
sys.path.insert(0, str(ROOT / "studies"))
import wfcommon  # noqa: E402
from record import command_line, git_commit  # noqa: E402

#: regime -> its entries (sim, theta_deg); docs/statistics.md section 9 says why each is hard
REGIMES = {
    "lobe-edge dielectric": [("sim01", 65), ("sim01", 50)],
    "heavy-tailed dielectric stack": [("sim03", 50), ("sim04", 50)],
    "metal under a coat": [("sim07", 40), ("sim10", 10)],
    "three-layer stack": [("sim15", 60), ("sim16", 60)],
    "bounded": [("sim06", 40), ("sim05", 40)],
}
REFERENCE_SEED0 = 1_000_001
HEADLINE = "0.05"


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact binomial interval of a proportion ``k / n``."""
    a = 1 - confidence
    lo = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def snakemake_round1(work: Path, seed: int, entries, chunks: int, cores: int) -> Path:
    """Round 1 of ``entries`` under master seed ``seed`` with ``chunks`` initial chunks (real pipeline)."""
    out = work / f"seed{seed}"
    sims = {}
    for sim, theta in entries:
        sims.setdefault(sim, []).append(theta)
    targets = [str(out / "estimates" / sim / f"theta{wfcommon.theta_label(t)}" / f"chunks{chunks}.json")
               for sim, t in entries]
    if all(Path(t).exists() for t in targets):
        return out
    campaign = "campaign={sims: {" + ", ".join(f"{s}: [{', '.join(f'{t:g}' for t in ts)}]" for s, ts in sims.items()) + "}}"
    cache = work / f"cache-seed{seed}"
    cmd = ["snakemake", "--profile", "configs/local", "--cores", str(cores), "--quiet", "rules",
           "--max-jobs-per-timespan", "100/1s", *targets,
           "--config", "preset=default", f"seed={seed}", f"outdir={out}", campaign,
           f"targets={{initial_chunks: {chunks}}}"]
    log = work / f"seed{seed}.log"
    with open(log, "w") as fh:
        rc = subprocess.run(cmd, cwd=ROOT, stdout=fh, stderr=subprocess.STDOUT,
                            env={**os.environ, "SIMCORE_CACHE": str(cache)}).returncode
    shutil.rmtree(cache, ignore_errors=True)
    if rc != 0:
        raise SystemExit(f"coverage: snakemake for seed {seed} failed (exit {rc}); see {log}")
    return out


def headline(est: dict) -> dict:
    return est["grids"]["polar"]["lobes"][HEADLINE]


def reference(dirs_by_realisation: list[list[Path]], cfg: dict) -> dict:
    """The pooled estimate of every quantity over all realisations, with its jackknife standard error
    over realisations (leave one out)."""
    from simcore.analysis.answer import entry_answer

    targets, cells = wfcommon.campaign_answer_settings(cfg["targets"], cfg["analysis"]["cells"])

    def value(groups):
        dirs = [d for g in groups for d in g]
        ans = entry_answer(dirs, wfcommon.read_json(dirs[0] / "summary.json"), targets, [float(HEADLINE)], [cells],
                           float(HEADLINE))
        return {q: lobe["value"] for q, lobe in headline(ans).items() if q in ("adm", "mdm")}

    full = value(dirs_by_realisation)
    n = len(dirs_by_realisation)
    loo = [value(dirs_by_realisation[:i] + dirs_by_realisation[i + 1:]) for i in range(n)]
    out = {}
    for q, v in full.items():
        vals = [x[q] for x in loo]
        mean = sum(vals) / n
        out[q] = {"value": v, "se": ((n - 1) / n * sum((x - mean) ** 2 for x in vals)) ** 0.5}
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40, help="replicates (master seeds 1..runs); 2 entries a regime")
    ap.add_argument("--realisations", type=int, default=8, help="surface realisations of the reference")
    ap.add_argument("--reference-chunks", type=int, default=2, help="campaign chunks per reference realisation")
    ap.add_argument("--regimes", default=",".join(REGIMES), help="comma-separated regime names")
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--work", default=str(ROOT / "results" / "coverage"))
    ap.add_argument("--md", default=None, help="write the table here (e.g. reports/coverage.md)")
    ap.add_argument("--csv", default=None, help="write every run's row here")
    args = ap.parse_args(argv)
    import yaml

    cfg = yaml.safe_load((ROOT / "configs" / "campaign" / "default.yaml").read_text())
    level = float(cfg["targets"]["decision_level"])
    regimes = {r: REGIMES[r] for r in args.regimes.split(",")}
    entries = [e for es in regimes.values() for e in es]
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    # ---- the references: pooled realisations
    ref_dirs = {e: [] for e in entries}
    for r in range(args.realisations):
        seed = REFERENCE_SEED0 + r
        out = snakemake_round1(work, seed, entries, args.reference_chunks, args.cores)
        for sim, theta in entries:
            ref_dirs[(sim, theta)].append([out / "runs" / "campaign" / sim / f"theta{wfcommon.theta_label(theta)}" / f"chunk{c}"
                                           for c in range(args.reference_chunks)])
        print(f"reference realisation {r + 1}/{args.realisations} ({time.perf_counter() - t0:.0f} s)", flush=True)
    refs = {e: reference(ref_dirs[e], cfg) for e in entries}

    # ---- the replicates: round 1 of the real pipeline, one master seed each
    rows = []
    for seed in range(1, args.runs + 1):
        out = snakemake_round1(work, seed, entries, int(cfg["targets"]["initial_chunks"]), args.cores)
        for regime, es in regimes.items():
            for sim, theta in es:
                est = wfcommon.read_json(out / "estimates" / sim / f"theta{wfcommon.theta_label(theta)}" /
                                         f"chunks{cfg['targets']['initial_chunks']}.json")
                for q, lobe in headline(est).items():
                    if q not in ("adm", "mdm"):
                        continue
                    ref = refs[(sim, theta)][q]["value"]
                    rows.append({"regime": regime, "sim": sim, "theta_deg": theta, "seed": seed, "quantity": q,
                                 "value": lobe["value"], "low": lobe["low"], "high": lobe["high"],
                                 "status": lobe["status"] or "open",
                                 "low_given_mask": lobe["low_given_mask"], "high_given_mask": lobe["high_given_mask"],
                                 "reference": ref, "reference_se": refs[(sim, theta)][q]["se"],
                                 "covered": lobe["low"] <= ref <= lobe["high"],
                                 "covered_given_mask": lobe["low_given_mask"] <= ref <= lobe["high_given_mask"]})
        print(f"replicate {seed}/{args.runs} ({time.perf_counter() - t0:.0f} s)", flush=True)
    seconds = time.perf_counter() - t0

    # ---- the table
    lines = ["# Coverage of the campaign's headline intervals, replicated through the real pipeline", "",
             f"Commit {git_commit(__file__, 'configs/campaign/default.yaml', 'workflow')}; "
             f"`{command_line(sys.argv if argv is None else [__file__, *argv])}`; {seconds:.0f} s on {args.cores} cores.", "",
             f"{args.runs} replicates (master seeds 1-{args.runs}: own photons, own surface realisation), round 1 of the "
             f"default campaign (its estimate after {cfg['targets']['initial_chunks']} chunk(s), the confidence spent over "
             f"{cfg['targets']['rounds']} looks). Reference: {args.realisations} realisations x {args.reference_chunks} "
             f"chunks pooled ({args.realisations * args.reference_chunks // int(cfg['targets']['initial_chunks'])}x a "
             "replicate's photons); its standard error is the jackknife over realisations. ADM and, for conductors, MDM "
             "count as runs of their own. Clopper-Pearson intervals at 95 %.", "",
             "| regime | entries | runs | coverage [95 % CP] | given the mask [95 % CP] | statuses (wrong) |",
             "|---|---|---|---|---|---|"]
    for regime, es in regimes.items():
        rs = [r for r in rows if r["regime"] == regime]
        k, k_mask, n = sum(r["covered"] for r in rs), sum(r["covered_given_mask"] for r in rs), len(rs)
        lo, hi = clopper_pearson(k, n)
        lo_m, hi_m = clopper_pearson(k_mask, n)
        statuses = {}
        for r in rs:
            wrong = (r["status"] == "resolved" and not r["covered"]) or (r["status"] == "bounded" and r["reference"] >= level)
            s = statuses.setdefault(r["status"], [0, 0])
            s[0] += 1
            s[1] += int(wrong)
        st = ", ".join(f"{s} {c} ({w})" for s, (c, w) in sorted(statuses.items()))
        names = ", ".join(f"{s} {t:g}°" for s, t in es)
        lines.append(f"| {regime} | {names} | {n} | {k / n:.3f} [{lo:.3f}, {hi:.3f}] | {k_mask / n:.3f} [{lo_m:.3f}, {hi_m:.3f}] | {st} |")
    lines += ["", "| entry | quantity | reference (% ± SE) | median value (%) | covered | covered given the mask |",
              "|---|---|---|---|---|---|"]
    for sim, theta in entries:
        for q in ("adm", "mdm"):
            rs = [r for r in rows if (r["sim"], r["theta_deg"], r["quantity"]) == (sim, theta, q)]
            if not rs:
                continue
            vals = sorted(r["value"] for r in rs)
            ref = refs[(sim, theta)][q]
            lines.append(f"| {sim} {theta:g}° | {q.upper()} | {100 * ref['value']:.3f} ± {100 * ref['se']:.3f} | "
                         f"{100 * vals[len(vals) // 2]:.3f} | {sum(r['covered'] for r in rs)}/{len(rs)} | "
                         f"{sum(r['covered_given_mask'] for r in rs)}/{len(rs)} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.md:
        wfcommon.write_text_atomic(args.md, text)
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
