#!/usr/bin/env bash
# Create (once) the project's virtual environment in .venv and install contactplan into it.
#
# The interpreter is the one scripts/find_python.sh finds ($PYTHON, python3.13/3.12/3 on
# PATH, or a pyenv version >= 3.12 in ~/.pyenv/versions). The first install fills about
# 1.3 GB: contactplan's own dependencies ~620 MB (drake and its solvers, scipy, numpy,
# matplotlib, the 80 MB ffmpeg of imageio-ffmpeg), the test extras the rest (zarr, pyarrow,
# PyAV, Ray); pip shows its progress. Source this file or run it; it exports VENV.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$ROOT/.venv}"
EXTRAS="${CONTACTPLAN_EXTRAS:-test}"

venv_ok() {
  [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1
}

if ! venv_ok; then
  PY="$(bash "$ROOT/scripts/find_python.sh")"
  echo "[contactplan] creating $VENV with $PY ($("$PY" --version 2>&1))"
  "$PY" -m venv "$VENV"
fi
stamp="$VENV/.contactplan-installed"
if [ ! -f "$stamp" ] || [ "$ROOT/pyproject.toml" -nt "$stamp" ]; then
  echo "[contactplan] installing contactplan[$EXTRAS] and its dependencies into $VENV (first time only: ~1.3 GB)"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --progress-bar on -e "$ROOT[$EXTRAS]"
  touch "$stamp"
fi
export VENV
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
