#!/usr/bin/env bash
# Set up (if needed) and run the test suite once, in random order (pytest-randomly).  The seed
# is printed first; rerun that order with `bash scripts/test.sh --randomly-seed=SEED`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
PY=${PYTHON:-python3}
seed=$($PY -c "import random; print(random.randrange(2**32))")
echo "test order: pytest-randomly, --randomly-seed=$seed"
exec $PY -m pytest -q -p randomly --randomly-seed="$seed" "$@"
