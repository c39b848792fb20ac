#!/usr/bin/env bash
# Run the demo in the project venv: ./run-demo.sh [design demo args...]
# (trim + linearise FASER over its envelope, print the mode table, plots under build/).
# Runs from the repo root.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$ROOT"

bash scripts/ensure_venv.sh

export PYTHONPATH="$ROOT"
export MPLBACKEND=Agg
# Small matrices everywhere: threaded BLAS only adds contention on 2 cores (10x slower
# scipy.linalg calls were measured under load). A caller's own setting wins.
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"

exec .venv/bin/python -m design demo "$@"
