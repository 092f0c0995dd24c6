#!/usr/bin/env bash
# Create (once) the project's virtual environment in .venv and install contactplan into it.
#
# drake 1.58 needs Python >= 3.12. The interpreter is, in order: $PYTHON if set, the
# first of python3.13 / python3.12 / python3 on PATH that is >= 3.12, or a pyenv
# version >= 3.12 if pyenv is installed. Source this file or run it; it exports VENV.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$ROOT/.venv}"
EXTRAS="${CONTACTPLAN_EXTRAS:-test}"

version_ok() {
  "$1" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1
}

find_python() {
  if [ -n "${PYTHON:-}" ]; then
    version_ok "$PYTHON" && { echo "$PYTHON"; return; }
    echo "PYTHON=$PYTHON is not Python >= 3.12" >&2; return 1
  fi
  for cand in python3.13 python3.12 python3; do
    if command -v "$cand" >/dev/null 2>&1 && version_ok "$cand"; then
      command -v "$cand"; return
    fi
  done
  if command -v pyenv >/dev/null 2>&1; then
    for v in $(pyenv versions --bare 2>/dev/null | sort -rV); do
      cand="$(pyenv root)/versions/$v/bin/python"
      if [ -x "$cand" ] && version_ok "$cand"; then echo "$cand"; return; fi
    done
  fi
  cat >&2 <<'MSG'
contactplan needs Python >= 3.12 (drake 1.58 wheels exist only for 3.12+).
Install one (e.g. `pyenv install 3.12`, or your distribution's python3.12) or point
PYTHON at it:  PYTHON=/path/to/python3.12 bash scripts/demo.sh
MSG
  return 1
}

if [ ! -x "$VENV/bin/python" ] || ! version_ok "$VENV/bin/python"; then
  PY="$(find_python)"
  echo "[contactplan] creating $VENV with $PY ($("$PY" --version 2>&1))"
  "$PY" -m venv "$VENV"
fi
stamp="$VENV/.contactplan-installed"
if [ ! -f "$stamp" ] || [ "$ROOT/pyproject.toml" -nt "$stamp" ]; then
  echo "[contactplan] installing contactplan[$EXTRAS] and its dependencies (drake is ~200 MB, once)"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet -e "$ROOT[$EXTRAS]"
  touch "$stamp"
fi
export VENV
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
