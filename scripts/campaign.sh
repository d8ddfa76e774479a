#!/usr/bin/env bash
# Set up (if needed) and run the whole campaign on its default profile into the report:
# reports/report.html (Snakemake's HTML report) and reports/*.md (the summary tables).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
${PYTHON:-python3} -m snakemake --cores "${CORES:-2}" "$@"
mkdir -p reports
${PYTHON:-python3} -m snakemake --cores "${CORES:-2}" --report reports/report.html "$@"
for table in results/summary/summary.md results/heitz/heitz_comparison.md results/scatmech/scatmech_comparison.md \
             results/accuracy/accuracy_summary.md results/accuracy/planner_decisions.md \
             results/accuracy/skip_savings.md; do
  if [ -f "$table" ]; then cp "$table" reports/; fi
done
