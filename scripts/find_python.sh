#!/usr/bin/env bash
# Print the path of a Python >= 3.12 (drake 1.58 has wheels for 3.12+ only), or explain and fail.
#
# In order: $PYTHON if set; the first of python3.13 / python3.12 / python3 on PATH that is
# >= 3.12; the newest pyenv version >= 3.12 under $PYENV_ROOT/versions (default
# ~/.pyenv/versions), whether or not the `pyenv` command itself is on PATH.
set -euo pipefail

version_ok() {
  "$1" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1
}

if [ -n "${PYTHON:-}" ]; then
  version_ok "$PYTHON" && { echo "$PYTHON"; exit 0; }
  echo "PYTHON=$PYTHON is not Python >= 3.12" >&2
  exit 1
fi
for cand in python3.13 python3.12 python3; do
  if command -v "$cand" >/dev/null 2>&1 && version_ok "$cand"; then
    command -v "$cand"
    exit 0
  fi
done
versions="${PYENV_ROOT:-$HOME/.pyenv}/versions"
if [ -d "$versions" ]; then
  for v in $(ls "$versions" | sort -rV); do
    cand="$versions/$v/bin/python"
    if [ -x "$cand" ] && version_ok "$cand"; then echo "$cand"; exit 0; fi
  done
fi
cat >&2 <<'MSG'
contactplan needs Python >= 3.12 (drake 1.58 wheels exist only for 3.12+).
Install one (e.g. `pyenv install 3.12`, or your distribution's python3.12) or point
PYTHON at it:  PYTHON=/path/to/python3.12 bash scripts/demo.sh
MSG
exit 1
