#!/usr/bin/env bash
# The main job: set everything up, plan a push of the box, write plan.json + figure + animation,
# check the plan, then execute it in Drake on the KUKA iiwa with a finger, closed loop (hybrid MPC,
# the rest of the contact sequence solved again from the measured state): sim.{json,png,html}.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/env.sh"
OUT="${1:-$ROOT/out/demo}"
"$VENV/bin/contactplan" push --slider box --start=-0.15,0.05,1.2 --out "$OUT"
"$VENV/bin/contactplan" check "$OUT/plan.json"
"$VENV/bin/contactplan" simulate "$OUT/plan.json" --robot iiwa --closed-loop --out "$OUT"
echo "[contactplan] done: $OUT/plan.json, $OUT/plan.png, $OUT/plan.gif, $OUT/plan.mp4, $OUT/sim.png, $OUT/sim.html (open it in a browser; log: $OUT/contactplan.log)"
