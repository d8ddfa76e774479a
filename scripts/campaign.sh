#!/usr/bin/env bash
# Set up (if needed) and run the whole campaign on its default preset into the report:
# reports/report.html (Snakemake's HTML report), reports/*.md|csv|png (the tables and figures) and
# reports/provenance.json (scripts/provenance.py: commit, preset, wall and CPU time per part, cores,
# CPU model, the heightfield cache's state, date).  Extra arguments go to every snakemake call,
# e.g. `bash scripts/campaign.sh --config preset=smoke outdir=results/smoke`.
#
# The default target runs in parts, each timed on its own under scripts/snakemake_cpu.py (which also
# splits Snakemake's own CPU from its jobs'):
#   campaign     simulations 1-16 through to the summary and stability  (target campaign_summary)
#   fast_model   the fast model beside the brute force, its margin, the planner, the decision map
#   validations  Heitz, SCATMECH, the ellipsometer, the accuracy-time study, the surface realisations
#   figures      the rest of the default target (the campaign's maps, lobes and renders)
#   report       snakemake --report
# A table that a part should have written and did not fails the run.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
PY=${PYTHON:-python3}
CORES=${CORES:-2}
OUTDIR=$($PY scripts/provenance.py outdir "$@")
parts=$(mktemp -d)
trap 'rm -rf "$parts"' EXIT
$PY scripts/provenance.py cache-state "$parts/cache-state"
started=$(date -u +%Y-%m-%dT%H:%M:%SZ)
mkdir -p reports
part() {  # part NAME [TARGETS...]: one snakemake call, its time and CPU into $parts/NAME.json
  local name=$1
  shift
  echo "campaign.sh: part $name" >&2
  $PY scripts/snakemake_cpu.py "$parts/$name.json" "$@" --profile configs/local --cores "$CORES" "${ARGS[@]}"
}
ARGS=("$@")
printf '%s\n' "$@" > "$parts/args"
part campaign campaign_summary
part fast_model smith_compare fast_margin planner_decisions decision_map
part validations heitz scatmech ellipsometry accuracy realisation_table
part figures
part report --report reports/report.html
cp "$parts/campaign.json" reports/snakemake_cpu.json
tables=(summary/summary.md summary/summary_by_angle.csv summary/verdict.csv summary/status_counts.json
        summary/stability.md summary/summary.png summary/threshold_dependence.png summary/cost.png
        heitz/heitz_comparison.md scatmech/scatmech_comparison.md
        accuracy/accuracy_summary.md accuracy/planner_decisions.md accuracy/planner_decisions.csv
        accuracy/skip_savings.md accuracy/realisation.md
        smith/smith_compare.md smith/smith_compare.csv smith/smith_compare.png smith/fast_margin.md
        decision_map/decision_map.md decision_map/decision_map.csv decision_map/decision_map.png)
for table in "${tables[@]}"; do
  if [ ! -f "$OUTDIR/$table" ]; then
    echo "campaign.sh: error: $OUTDIR/$table was not written" >&2
    exit 1
  fi
done
for table in "${tables[@]}"; do cp "$OUTDIR/$table" reports/; done
$PY scripts/provenance.py write reports/provenance.json --parts "$parts" --cache "$parts/cache-state" \
  --started "$started" --args-file "$parts/args" --outdir "$OUTDIR" --cores "$CORES" --tables "${tables[@]##*/}"
