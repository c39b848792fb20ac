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

rc=0
.venv/bin/python -m pytest "$@" || rc=$?
if [ "$rc" -eq 5 ]; then
    echo "run-tests.sh: FAILED: pytest collected no tests (exit code 5)" >&2
fi
exit "$rc"
