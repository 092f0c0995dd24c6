#!/usr/bin/env bash
# The main job: set everything up, plan a push of the box, write plan.json + figure + animation,
# then execute the plan in a Drake simulation under the hybrid MPC, planning again from the measured
# pose if it ends more than 1 cm or 5 deg off (sim_closed_loop.{json,png}).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/env.sh"
OUT="${1:-$ROOT/out/demo}"
"$VENV/bin/contactplan" push --slider box --start=-0.15,0.05,1.2 --out "$OUT"
"$VENV/bin/contactplan" check "$OUT/plan.json"
"$VENV/bin/contactplan" simulate "$OUT/plan.json" --closed-loop --replan 2
echo "[contactplan] done: $OUT/plan.json, $OUT/plan.png, $OUT/plan.gif, $OUT/plan.mp4, $OUT/sim_closed_loop.png (log: $OUT/contactplan.log)"
