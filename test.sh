#!/usr/bin/env bash
# Run the whole test suite on two pytest-xdist workers (DRILL_TWIN_TEST_WORKERS=0: one process;
# pytest arguments pass through, e.g. ./test.sh -k bag -x).
source "$(dirname "$0")/scripts/venv.sh"
cd "$root"
exec python -m pytest -n "${DRILL_TWIN_TEST_WORKERS:-2}" --dist loadgroup "$@"
