#!/usr/bin/env bash
# Create (or refresh) the project venv in <repo root>/.venv from requirements.lock.
# Re-runs are fast: pip is only invoked when .venv/.stamp does not hold the
# sha256 of requirements.lock. Works from any cwd. Stage lines go to stderr so
# that the stdout of the calling script stays clean.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

VENV=.venv
LOCK=requirements.lock
STAMP="$VENV/.stamp"

say() { echo "[ensure_venv] $*" >&2; }

# Serialise concurrent runs in the same tree (several people/scripts may call
# this at once). flock is optional (util-linux); lock the script file itself.
if command -v flock >/dev/null 2>&1; then
    exec 9<"${BASH_SOURCE[0]}"
    flock 9
fi

is_py311() { "$1" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)' >/dev/null 2>&1; }

# Stage 1: the venv itself.
if [ -x "$VENV/bin/python" ] && is_py311 "$VENV/bin/python" \
        && "$VENV/bin/python" -m pip --version >/dev/null 2>&1; then
    say "venv: $ROOT/$VENV exists (Python 3.11), reusing it"
else
    PY=""
    if command -v python3.11 >/dev/null 2>&1 && is_py311 python3.11; then
        PY=python3.11
    elif command -v python3 >/dev/null 2>&1 && is_py311 python3; then
        PY=python3
    else
        echo "ensure_venv: Python 3.11 is required (neither python3.11 nor python3 is 3.11)" >&2
        exit 1
    fi
    if [ -e "$VENV" ]; then
        say "venv: $ROOT/$VENV is missing, broken or not 3.11, recreating it with $PY"
        rm -rf "$VENV"
    else
        say "venv: creating $ROOT/$VENV with $PY ($(command -v "$PY"))"
    fi
    "$PY" -m venv "$VENV"
fi

# Stage 2: the packages.
want="$("$VENV/bin/python" -c 'import hashlib, sys; print(hashlib.sha256(open(sys.argv[1], "rb").read()).hexdigest())' "$LOCK")"
have="$(cat "$STAMP" 2>/dev/null || true)"
if [ "$want" = "$have" ]; then
    say "packages: up to date with $LOCK (sha256 ${want:0:12}), skipping pip install"
else
    say "packages: installing $LOCK (sha256 ${want:0:12}) with pip, this can take a few minutes"
    rm -f "$STAMP"
    start=$SECONDS
    "$VENV/bin/python" -m pip install --no-input --disable-pip-version-check \
        --progress-bar off -q -r "$LOCK" 1>&2
    echo "$want" > "$STAMP"
    say "packages: installed in $((SECONDS - start)) s"
fi

say "ready: $ROOT/$VENV/bin/python"
