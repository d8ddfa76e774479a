#!/usr/bin/env bash
# Set up (if needed) and run the whole campaign on its default preset into the report:
# reports/report.html (Snakemake's HTML report), reports/*.md|csv (the tables) and
# reports/provenance.json (commit, preset, wall times, date, cores).
# The campaign part (simulations 1-16 through to the summary, target `campaign_summary`) runs
# first and is timed on its own; then everything else of the default target.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
PY=${PYTHON:-python3}
CORES=${CORES:-2}
started=$(date -u +%Y-%m-%dT%H:%M:%SZ)
t0=$(date +%s)
# the campaign part runs under scripts/snakemake_cpu.py, which accounts for Snakemake's own CPU time
mkdir -p reports
# configs/local: the local profile (its job rate window keeps Snakemake's own CPU share small)
$PY scripts/snakemake_cpu.py reports/snakemake_cpu.json campaign_summary --profile configs/local --cores "$CORES" "$@"
t1=$(date +%s)
$PY -m snakemake --profile configs/local --cores "$CORES" "$@"
t2=$(date +%s)
mkdir -p reports
$PY -m snakemake --profile configs/local --cores "$CORES" --report reports/report.html "$@"
OUTDIR=$($PY - "$@" <<'PYEOF'
import sys, yaml
preset, outdir = "default", None
args = sys.argv[1:]
for i, a in enumerate(args):
    for tok in args[i + 1:] if a == "--config" else []:
        if tok.startswith("-"):
            break
        key, _, val = tok.partition("=")
        if key == "preset":
            preset = val
        if key == "outdir":
            outdir = val
print(outdir or yaml.safe_load(open(f"configs/campaign/{preset}.yaml"))["outdir"])
PYEOF
)
for table in "$OUTDIR"/summary/summary.md "$OUTDIR"/summary/summary_by_angle.csv "$OUTDIR"/summary/verdict.csv \
             "$OUTDIR"/summary/status_counts.json "$OUTDIR"/summary/stability.md "$OUTDIR"/heitz/heitz_comparison.md "$OUTDIR"/scatmech/scatmech_comparison.md \
             "$OUTDIR"/accuracy/accuracy_summary.md "$OUTDIR"/accuracy/planner_decisions.md "$OUTDIR"/accuracy/planner_decisions.csv \
             "$OUTDIR"/accuracy/skip_savings.md "$OUTDIR"/accuracy/realisation.md \
             "$OUTDIR"/smith/smith_compare.md "$OUTDIR"/smith/smith_compare.csv "$OUTDIR"/smith/smith_compare.png \
             "$OUTDIR"/decision_map/decision_map.md "$OUTDIR"/decision_map/decision_map.csv "$OUTDIR"/decision_map/decision_map.png; do
  if [ -f "$table" ]; then cp "$table" reports/; fi
done
for fig in summary.png threshold_dependence.png cost.png; do
  if [ -f "$OUTDIR/summary/$fig" ]; then cp "$OUTDIR/summary/$fig" reports/; fi
done
$PY - "$started" "$((t1 - t0))" "$((t2 - t0))" "$CORES" "$OUTDIR" "$*" <<'PYEOF'
import json, os, subprocess, sys
started, campaign_s, all_s, cores, outdir, args = sys.argv[1:7]
commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip())
cfg = json.load(open(os.path.join(outdir, "summary", "status_counts.json"))) if os.path.exists(os.path.join(outdir, "summary", "status_counts.json")) else None
prov = {"commit": commit, "uncommitted_changes": dirty, "snakemake_args": args or "(default preset)", "outdir": outdir,
        "started_utc": started, "wall_s": {"campaign_summary": int(campaign_s), "default_target": int(all_s)},
        "cores": int(cores), "machine_cores": os.cpu_count(), "status_counts": cfg,
        "campaign_cpu": json.load(open("reports/snakemake_cpu.json"))}
json.dump(prov, open("reports/provenance.json", "w"), indent=1)
print(json.dumps(prov, indent=1))
PYEOF
