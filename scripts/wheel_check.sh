#!/usr/bin/env bash
# Build contactplan's wheel, install it with its dependencies into a fresh virtual environment
# outside the checkout, and use the installed command from there: version, doctor, a plan
# (the shipped sliders are package data), the checker, a simulation. What CI runs after the tests.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/env.sh"
WORK="$(mktemp -d "${TMPDIR:-/tmp}/contactplan-wheel.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT
BASE="$("$VENV/bin/python" -c 'import sys; print(sys._base_executable)')"

echo "[wheel] building the wheel"
"$VENV/bin/python" -m pip wheel --no-deps --quiet -w "$WORK/dist" "$ROOT"
echo "[wheel] installing $(basename "$WORK"/dist/contactplan-*.whl) into a fresh venv ($("$BASE" --version))"
"$BASE" -m venv "$WORK/venv"
"$WORK/venv/bin/python" -m pip install --quiet --upgrade pip
"$WORK/venv/bin/python" -m pip install --quiet "$WORK"/dist/contactplan-*.whl
echo "[wheel] environment: $(du -sh "$WORK/venv" | cut -f1)"

cd "$WORK"  # nothing of the checkout on the path: only the installed package and its data
CP="$WORK/venv/bin/contactplan"
"$CP" --version
"$CP" doctor
"$CP" push --slider box --start=-0.1,0.05,0.3 --out "$WORK/out"
"$CP" check "$WORK/out/plan.json"
"$CP" simulate "$WORK/out/plan.json" --no-media
test -s "$WORK/out/plan.gif" && test -s "$WORK/out/plan.mp4" && test -s "$WORK/out/contactplan.log"
echo "[wheel] the installed wheel works"
