#!/usr/bin/env bash
# `make demo`: everything semmap can do, on the committed example scan. Each stage joins when it lands.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/demo}
SEMMAP=${SEMMAP:-.venv/bin/semmap}
SCAN=example_data/home3
mkdir -p "$OUT"

echo "== semmap validate $SCAN"
"$SEMMAP" validate "$SCAN"

echo "== semmap synth $OUT/synth-tiny (a fresh synthetic scan with exact ground truth)"
"$SEMMAP" synth "$OUT/synth-tiny" --preset tiny --seed 7 --frames 40 --width 320 --height 240 --force
"$SEMMAP" validate "$OUT/synth-tiny" --quiet && echo "synth-tiny: valid"

echo "== semmap floorplan $SCAN $OUT (Sigma-FP: walls with thickness, doors, windows, rooms)"
"$SEMMAP" floorplan "$SCAN" "$OUT" --force
echo "== semmap eval floorplan $OUT $SCAN"
"$SEMMAP" eval floorplan "$OUT" "$SCAN"
echo "floor plan drawings: $OUT/floorplan/floorplan.svg, $OUT/floorplan/floorplan.png; report: $OUT/eval/floorplan/report.md"
