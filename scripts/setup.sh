#!/usr/bin/env bash
# Installs everything the campaign and the tests need (idempotent; PyPI only); Mitsuba 3 for
# `simcore pbrdf` and its tests (optional elsewhere).
# pySCATMECH compiles from source (a few minutes, needs g++) and imports numpy at build time
# without declaring it, so numpy goes first.  The project itself is always (re)installed in
# editable mode from this checkout, so `simcore` on PATH runs this checkout's code.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
PIP="$PY -m pip install --quiet --disable-pip-version-check"
if ! $PY -c "import embreex, OpenEXR, numba, scipy, pySCATMECH, snakemake, pytest, pytest_randomly, hypothesis, refractiveindex, colour, mitsuba" >/dev/null 2>&1; then
  $PIP "numpy>=1.26"
  $PIP -e ".[workflow,scatmech,test,mitsuba]"
else
  $PIP --no-deps -e .
fi
