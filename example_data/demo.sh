#!/usr/bin/env bash
# `make demo`: everything semmap can do, on the committed example scan. Each stage joins when it lands.
# Everything it writes lies under OUT (default out/demo; `make demo DEMO_OUT=DIR`); nothing else changes.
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

echo "== semmap refine-detections $OUT/synth-tiny $OUT/tiny-refined (propagate, match, Bayes-filter, re-propose)"
"$SEMMAP" refine-detections "$OUT/synth-tiny" "$OUT/tiny-refined" --force
echo "== semmap eval detections: the simulated detector's own output, then the refined detections"
"$SEMMAP" eval detections "$OUT/synth-tiny" "$OUT/synth-tiny"
"$SEMMAP" eval detections "$OUT/tiny-refined" "$OUT/synth-tiny"
echo "== semmap objects --detections: the object map of the refined detections, next to the raw ones"
"$SEMMAP" objects "$OUT/synth-tiny" "$OUT/tiny-raw" --force --quiet
"$SEMMAP" eval objects "$OUT/tiny-raw" "$OUT/synth-tiny"
"$SEMMAP" objects "$OUT/synth-tiny" "$OUT/tiny-refined" --detections "$OUT/tiny-refined" --force --quiet
"$SEMMAP" eval objects "$OUT/tiny-refined" "$OUT/synth-tiny"

DATA="${SEMMAP_DATA_DIR:-../shared/data}"
MODEL="$DATA/models/yolox_nano/yolox_nano.onnx"
KITCHEN="$DATA/7scenes_redkitchen_1000"
if [ -f "$MODEL" ] && [ -d "$KITCHEN" ]; then
  echo "== semmap import 7scenes + semmap detect --arch yolox (a real ONNX detector on 10 real kitchen frames)"
  "$SEMMAP" import 7scenes "$KITCHEN" "$OUT/kitchen10" --stride 100 --link --force --quiet
  "$SEMMAP" detect "$OUT/kitchen10" --model "$MODEL" --arch yolox
else
  echo "== semmap detect: skipped ($MODEL or $KITCHEN not found; docs/detect.md says where to get models)"
fi

echo "== semmap floorplan $SCAN $OUT (Sigma-FP: walls with thickness, doors, windows, rooms)"
"$SEMMAP" floorplan "$SCAN" "$OUT" --force
echo "== semmap eval floorplan $OUT $SCAN"
"$SEMMAP" eval floorplan "$OUT" "$SCAN"
echo "floor plan drawings: $OUT/floorplan/floorplan.svg, $OUT/floorplan/floorplan.png; report: $OUT/eval/floorplan/report.md"

echo "== semmap run --list (every stage a pipeline file can name, with what it reads and writes)"
"$SEMMAP" run --list
echo "== semmap run example_data/pipeline_full.toml $SCAN $OUT/run (every stage and evaluation from one pipeline file)"
"$SEMMAP" run example_data/pipeline_full.toml "$SCAN" "$OUT/run" --force
echo "== semmap batch + semmap report (the nightly job on dask: history and HTML report)"
# example_data/batch_home.toml's pipeline over the example scan, written under $OUT with a history of
# this demo run alone (a nightly job keeps appending to one history; the demo starts a fresh one)
mkdir -p "$OUT/batch"
rm -f "$OUT/batch/history.parquet"
cat > "$OUT/batch/batch.toml" <<BATCH
pipeline = "$PWD/example_data/pipeline_home.toml"
scans = ["$PWD/$SCAN"]
output = "."
history = "history.parquet"
BATCH
"$SEMMAP" batch "$OUT/batch/batch.toml" --workers 2
"$SEMMAP" report "$OUT/batch/history.parquet" "$OUT/report"
echo "report: $OUT/report/report.html"

echo "== semmap objects $SCAN $OUT (LTC-Mapping: 3D boxes with corner visibility flags, duplicates merged, classes fused)"
"$SEMMAP" objects "$SCAN" "$OUT" --force
echo "== semmap eval objects $OUT $SCAN"
"$SEMMAP" eval objects "$OUT" "$SCAN"
echo "object map: $OUT/objects/objects.png (top view over the floor plan), objects.glb, objects.parquet"

echo "== semmap objects --backend voxels (Voxeland: Dirichlet evidence per voxel and per instance, uncertainty)"
"$SEMMAP" objects "$SCAN" "$OUT/voxels" --backend voxels --force
"$SEMMAP" eval objects "$OUT/voxels" "$SCAN"
echo "voxel map: $OUT/voxels/objects/objects.ply (by instance), uncertainty.ply, reobserve.parquet"

echo "== semmap places $OUT $OUT (each floor-plan room categorized from the objects mapped in it)"
"$SEMMAP" places "$OUT" "$OUT" --force
echo "== semmap places plan-views (where a pan camera should look along the drive: the MDP policy)"
"$SEMMAP" places plan-views "$OUT" --path "$SCAN/gt/trajectory.parquet" --policy mdp
echo "== semmap places simulate $OUT/synth-tiny $OUT/places-sim (simulated pan policies through the synthetic home)"
"$SEMMAP" places simulate "$OUT/synth-tiny" "$OUT/places-sim" --force
echo "== semmap eval places $OUT/places-sim $OUT/synth-tiny (each policy's traces against the true rooms)"
"$SEMMAP" eval places "$OUT/places-sim" "$OUT/synth-tiny"

echo "== semmap refine-poses $SCAN $OUT/home3-refined (the AMCL-like poses smoothed against the scan's depth)"
"$SEMMAP" refine-poses "$SCAN" "$OUT/home3-refined" --force
echo "== the object map again, on the refined poses"
"$SEMMAP" objects "$OUT/home3-refined" "$OUT/refined" --force --quiet
"$SEMMAP" eval objects "$OUT/refined" "$SCAN"

echo "== two visits (semmap synth --sessions 2 --change 0.3): the second session updates the first one's map"
"$SEMMAP" synth "$OUT/visits" --preset tiny --seed 4 --sessions 2 --change 0.3 --force --quiet
"$SEMMAP" objects "$OUT/visits/session1" "$OUT/visit1" --force --quiet
"$SEMMAP" objects "$OUT/visits/session2" "$OUT/visit2" --map "$OUT/visit1" --force
"$SEMMAP" eval objects "$OUT/visit2" "$OUT/visits/session2"

echo "== semmap localize: a SIFT map of every 4th frame of the refined scan, AKAZE queries from the frames between"
"$SEMMAP" localize build-map "$OUT/home3-refined" "$OUT/locmap" --set frame_stride=4 --force --quiet
"$SEMMAP" localize query "$OUT/locmap" "$SCAN" "$OUT/loc-akaze" --detector akaze --matcher coplamatch \
  --set frame_stride=4 --set frame_offset=2 --force
"$SEMMAP" eval localize "$OUT/loc-akaze" "$SCAN"
