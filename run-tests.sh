#!/usr/bin/env bash
# Run the test suite in the project venv: ./run-tests.sh [pytest args...]
# Runs from the repo root (so pytest picks up pyproject.toml / testpaths);
# path arguments are therefore relative to the repo root.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$ROOT"

bash scripts/ensure_venv.sh

export PYTHONPATH="$ROOT"
export MPLBACKEND=Agg
# The venv's console scripts (fmucontainer, used as a second FMI host by the tests).
export PATH="$ROOT/.venv/bin:$PATH"
# Small matrices everywhere: threaded BLAS only adds contention on 2 cores (10x slower
# scipy.linalg calls were measured under load). A caller's own setting wins.
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"

rc=0
.venv/bin/python -m pytest "$@" || rc=$?
if [ "$rc" -eq 5 ]; then
    echo "run-tests.sh: FAILED: pytest collected no tests (exit code 5)" >&2
fi
exit "$rc"
