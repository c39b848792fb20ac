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

exec .venv/bin/python -m design demo "$@"
