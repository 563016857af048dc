#!/usr/bin/env bash
# The install check (`make install-check`, part of `make test`): what a new user gets from
# `pip install motorik`. Installs the wheel that `make` built into a fresh venv and, from a
# directory outside the checkout (so nothing resolves to the source tree), runs the CLI on a
# shipped skill. Fails on the first command that fails; prints what it ran.
#   usage: tools/install_check.sh WHEEL PYTHON
set -euo pipefail
wheel=$(readlink -f "$1")
python=${2:-python3}
work=$(mktemp -d "${TMPDIR:-/tmp}/motorik-install-check.XXXXXX")
trap 'rm -rf "$work"' EXIT
echo "install check: $(basename "$wheel") into a fresh venv in $work"
"$python" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet --upgrade pip 2>&1 | grep -v '^WARNING: Location' || true
"$work/venv/bin/python" -m pip install --quiet "$wheel" 2>&1 | grep -v '^WARNING: Location' || true
"$work/venv/bin/python" -c "import motorik.runtime" || { echo "install check: the wheel did not install"; exit 1; }
mkdir -p "$work/user" && cd "$work/user"
run() { echo "+ $*"; "$@" > "$work/out.txt" 2>&1 || { cat "$work/out.txt"; echo "install check FAILED: $*"; exit 1; }
        if grep -q "Traceback" "$work/out.txt"; then cat "$work/out.txt"; echo "install check FAILED (traceback): $*"; exit 1; fi; }
export OPENBLAS_NUM_THREADS=1
bin="$work/venv/bin"
run "$bin/motorik" --help
run "$bin/motorik" check reach travelling_salesman
run "$bin/motorik" check tball
run "$bin/motorik" run reach --fast --duration 1.0 --no-bus --no-plot --log "$work/user/reach.mcap"
run "$bin/motorik" log info "$work/user/reach.mcap"
run "$bin/motorik" run reach --fast --no-log --no-bus --no-plot
# the product never reaches the lab: outside the checkout there is no `lab` to import
if "$bin/python" -c "import lab" 2>/dev/null; then echo "install check FAILED: 'import lab' works from the installed package"; exit 1; fi
echo "install check: ok (motorik --help, check, run --fast, log info from $work/user)"
