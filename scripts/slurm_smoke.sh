#!/usr/bin/env bash
# The cluster path end to end: the smoke campaign through a real SLURM (scripts/slurm_local.sh),
# submitted by `snakemake --executor slurm` with the project's cluster profile configs/slurm plus
# only the local partition name; then the report; then the identity check against a local
# `--cores 2` run of the same commit and preset (scripts/compare_merged.py, exactly: every merged
# summary.json field with the ray-cast counts, EXR channel and npz array; the summary tables and
# status_counts.json; the interval estimates and allocation rounds; only measured times,
# versions and host names left out). Exits 0 only if all of that holds; stops the local SLURM
# again if this script started it.
#
#   bash scripts/slurm_smoke.sh                          # both runs from scratch
#   bash scripts/slurm_smoke.sh --reference results/ci-smoke
#       # compare with an existing local --cores 2 smoke run of this commit instead of making one
#
# Outputs: results/slurm-smoke (the SLURM run, report.html in it) and results/slurm-smoke-local.
set -uo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
OUT=results/slurm-smoke
REFERENCE=results/slurm-smoke-local
MAKE_REFERENCE=1
case "${1:-}" in
  "") ;;
  --reference)
    [ -n "${2:-}" ] || { echo "slurm_smoke: --reference needs a directory" >&2; exit 2; }
    REFERENCE=$2
    MAKE_REFERENCE=0
    [ -d "$REFERENCE/merged" ] || { echo "slurm_smoke: --reference $REFERENCE: no merged results there" >&2; exit 2; }
    # compare_merged.py also needs its summary tables and estimates: say so before the SLURM run
    for d in summary estimates; do
      [ -d "$REFERENCE/$d" ] || { echo "slurm_smoke: --reference $REFERENCE: no $d/ there" >&2; exit 2; }
    done
    ;;
  *) echo "slurm_smoke: usage: bash scripts/slurm_smoke.sh [--reference LOCAL_OUTDIR]" >&2; exit 2 ;;
esac

STARTED=0
TMP=$(mktemp -d)
cleanup() {
  rm -rf "$TMP"
  if [ "$STARTED" -eq 1 ]; then bash scripts/slurm_local.sh stop; fi
}
trap cleanup EXIT
fail() { echo "slurm_smoke: FAILED: $*" >&2; exit 1; }
now() { date +%s; }
T0=$(now)

if ! bash scripts/slurm_local.sh status >/dev/null 2>&1; then
  STARTED=1
  bash scripts/slurm_local.sh start || fail "could not start the local SLURM"
fi
PARTITION=$(sinfo -h -o %P | tr -d '*' | head -n 1)
[ -n "$PARTITION" ] || fail "the local SLURM has no partition"
T_START=$(now)

# The project's cluster profile, with only the partition replaced by the local one.
mkdir -p "$TMP/profile"
$PY - "$PARTITION" "$TMP/profile/config.yaml" <<'EOF' || fail "could not derive the test profile"
import sys, yaml
profile = yaml.safe_load(open("configs/slurm/config.yaml"))
profile["default-resources"]["slurm_partition"] = sys.argv[1]
yaml.safe_dump(profile, open(sys.argv[2], "w"), sort_keys=False)
EOF
echo "slurm_smoke: profile configs/slurm with default-resources.slurm_partition=$PARTITION"

rm -rf "$OUT"
$PY -m snakemake --profile "$TMP/profile" --config preset=smoke "outdir=$OUT" >"$TMP/slurm-run.log" 2>&1
rc=$?
cp "$TMP/slurm-run.log" "$OUT.log" 2>/dev/null || true
[ "$rc" -eq 0 ] || { tail -40 "$TMP/slurm-run.log" >&2; fail "snakemake --executor slurm exited $rc (log: $OUT.log)"; }
T_SLURM=$(now)
# Every job that was not a local rule ran as a SLURM job, and the accounting knows each of them.
IDS=$(grep -o "has been submitted with SLURM jobid [0-9]*" "$TMP/slurm-run.log" | awk '{ print $NF }' | paste -sd, -)
[ -n "$IDS" ] || fail "no job went through SLURM"
N_SUBMITTED=$(echo "$IDS" | tr ',' '\n' | wc -l)
sacct -X -n -P -j "$IDS" -o JobIDRaw,State >"$TMP/sacct.txt" || fail "sacct"
N_KNOWN=$(wc -l <"$TMP/sacct.txt")
N_COMPLETED=$(grep -c "|COMPLETED$" "$TMP/sacct.txt")
echo "slurm_smoke: SLURM run: $N_SUBMITTED jobs submitted; sacct: $N_COMPLETED COMPLETED," \
  "$((N_KNOWN - N_COMPLETED)) other (a failed attempt is retried: profile retries)"
[ "$N_KNOWN" -eq "$N_SUBMITTED" ] || fail "sacct knows $N_KNOWN of the $N_SUBMITTED submitted jobs"
$PY -m snakemake -n --config preset=smoke "outdir=$OUT" >"$TMP/dry.log" 2>&1 || fail "dry run after the SLURM run failed"
grep -q "Nothing to be done" "$TMP/dry.log" || { cat "$TMP/dry.log" >&2; fail "the SLURM run left jobs to do"; }

$PY -m snakemake --config preset=smoke "outdir=$OUT" --report "$OUT/report.html" >"$TMP/report.log" 2>&1 \
  || { tail -20 "$TMP/report.log" >&2; fail "report"; }
test -s "$OUT/report.html" || fail "no report $OUT/report.html"
test -s "$OUT/summary/summary.md" || fail "the SLURM run wrote no $OUT/summary/summary.md"
T_REPORT=$(now)

if [ "$MAKE_REFERENCE" -eq 1 ]; then
  rm -rf "$REFERENCE"
  $PY -m snakemake --profile configs/local --cores 2 --config preset=smoke "outdir=$REFERENCE" --quiet rules >"$TMP/local-run.log" 2>&1 \
    || { tail -40 "$TMP/local-run.log" >&2; fail "the local --cores 2 run"; }
fi
T_LOCAL=$(now)

$PY scripts/compare_merged.py "$OUT" "$REFERENCE" || fail "the SLURM run and the local run differ"
T_END=$(now)
echo "slurm_smoke: timing: start SLURM $((T_START - T0)) s, SLURM run $((T_SLURM - T_START)) s," \
  "report $((T_REPORT - T_SLURM)) s, local run $((T_LOCAL - T_REPORT)) s, compare $((T_END - T_LOCAL)) s;" \
  "total $((T_END - T0)) s"
echo "slurm_smoke: passed"
