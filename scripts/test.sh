#!/usr/bin/env bash
# Set everything up and run the test suite (what CI runs).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/env.sh"
cd "$ROOT"
"$VENV/bin/python" -m pytest "$@"
