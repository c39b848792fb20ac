#!/usr/bin/env bash
# The main job, in the project venv: ./run-demo.sh [design demo args...]
#   1. design: trim and linearise FASER over its envelope, mode table, plots,
#      extended local stability (python -m design demo);
#   2. FMUs: build the aircraft, fault injector, controller and FDI filter
#      bank FMUs, running the missing design steps first (H-infinity
#      controller, polytopic gain schedule, affine LPV FDI model, filter bank);
#   3. co-simulate the default fault scenario through the FMUs with the fmpy
#      harness, print the metrics table, write CSV, summary and plots.
# Everything goes under build/. Runs from the repo root.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$ROOT"

bash scripts/ensure_venv.sh

export PYTHONPATH="$ROOT"
export MPLBACKEND=Agg
# Small matrices everywhere: threaded BLAS only adds contention on 2 cores (10x slower
# scipy.linalg calls were measured under load). A caller's own setting wins.
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"

PY=.venv/bin/python
echo "== 1/3 design: trim locus, linearisation, modes, extended local stability"
"$PY" -m design demo "$@"
echo
echo "== 2/3 FMUs: design artifacts and FMU build (build/fmus)"
"$PY" -m fmus build -o build/fmus
echo
echo "== 3/3 co-simulation of harness/scenarios/default.toml through the FMUs (build/results/default)"
"$PY" -m harness run harness/scenarios/default.toml -o build/results/default
