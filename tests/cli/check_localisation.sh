#!/bin/bash
# slaim run's two other modes on a tiny synthetic room: asynchronous mapping
# (mapping.asynchronous) with its latencies in metrics.json, then localisation against its
# checkpoint (--map), with bad maps and mismatched settings refused by name.
# Usage: check_localisation.sh SLAIM_BINARY WORK_DIR
source "$(dirname "$0")/cli_support.sh" "$@"
# The number after "KEY": in file $1.
json_value() { grep -o "\"$2\": [-0-9.e+]*" "$1" | head -1 | cut -d' ' -f2; }
# Fails unless metrics.json $1 has an ATE RMSE below $2 m.
expect_ate_below() {
  local rmse
  rmse=$(json_value "$1" rmse_m)
  awk -v r="$rmse" -v bound="$2" 'BEGIN { exit !(r != "" && r + 0 < bound) }' || fail "$1: ATE RMSE '$rmse' m is not below $2"
}

# configs/ci.yaml's settings on 6 frames.
cat > "$work/tiny.yaml" <<'YAML'
dataset: {type: synthetic, path: .}
synthetic: {width: 80, height: 60, frames: 6}
scene: {box_min: [-2.1, -1.6, -0.1], box_max: [2.1, 1.6, 2.7], cell_size: 0.02}
field: {log2_table_size: 14}
loss: {sigma: 0.02, lambda_kl: 1.0}
render: {grid_resolution: 64}
tracking: {iterations: 8, rays: 256, pyramid_level: 1}
mapping: {keyframe_interval: 4, interval: 4, rays: 512, first_frame_iterations: 60, local_iterations: 6,
          global_iterations: 6, pyramid_level: 1}
output: {mesh_voxel_size: 0.08, views: 0, quality_views: 0}
YAML

# The first pass maps asynchronously; its checkpoint is the map of the second.
first="$work/first"
"$slaim" run "$work/tiny.yaml" --out "$first" --set mapping.asynchronous=true > "$work/first.txt" 2>&1 ||
  fail "slaim run asynchronous: $(tail -3 "$work/first.txt")"
grep -q '"mode": "slam"' "$first/metrics.json" || fail "the first pass's metrics.json does not say mode slam"
grep -q '"mapping": "asynchronous"' "$first/metrics.json" || fail "the asynchronous run's metrics.json does not say so"
grep -q '"latency_s": {"mean".*"frames": 6, "per_frame"' "$first/metrics.json" ||
  fail "the asynchronous run has no latency of 6 frames"
[ "$(grep -vc '^#' "$first/trajectory.txt")" = 6 ] || fail "the asynchronous trajectory.txt should hold 6 poses"
[ -s "$first/mesh.ply" ] && [ -s "$first/checkpoint/map.yaml" ] || fail "the asynchronous run wrote no mesh or checkpoint"
expect_ate_below "$first/metrics.json" 0.015

# The second pass: the same room and path with noisy, holed depth, against the first pass's map.
second="$work/second"
"$slaim" run "$work/tiny.yaml" --map "$first/checkpoint" --out "$second" --set synthetic.depth_noise=0.002 \
  --set synthetic.hole_fraction=0.05 > "$work/second.txt" 2>&1 || fail "slaim run --map: $(tail -3 "$work/second.txt")"
grep -q '"mode": "localisation"' "$second/metrics.json" || fail "the localisation's metrics.json does not say mode localisation"
grep -q '"first_pose": "ground truth"' "$second/metrics.json" || fail "the localisation's metrics.json does not say where frame 0 was placed"
grep -q '"keyframes": 0' "$second/metrics.json" || fail "a localisation made keyframes"
[ "$(grep -vc '^#' "$second/trajectory.txt")" = 6 ] || fail "the localisation's trajectory.txt should hold 6 poses"
[ -e "$second/mesh.ply" ] || [ -e "$second/checkpoint" ] && fail "a localisation wrote a mesh or a checkpoint of the map it did not change"
expect_ate_below "$second/metrics.json" 0.01

expect_error "$work/nothing" "$slaim" run "$work/tiny.yaml" --map "$work/nothing" --out "$work/bad"
[ -e "$work/bad" ] && fail "a run with a bad --map wrote its output folder"
expect_error "render.grid_resolution is 64 in the map's settings and 32" "$slaim" run "$work/tiny.yaml" \
  --map "$first/checkpoint" --out "$work/bad" --set render.grid_resolution=32
expect_error "field.log2_table_size" "$slaim" run "$work/tiny.yaml" --map "$first/checkpoint" --out "$work/bad" \
  --set field.log2_table_size=13
expect_error "mapping.queue_length" "$slaim" run "$work/tiny.yaml" --out "$work/bad" --set mapping.queue_length=0
# Ctrl-C during asynchronous mapping: the queued frames are mapped, then everything is written.
poses_in() { [ -f "$1" ] && grep -vc '^#' "$1" || echo 0; }
"$slaim" run "$work/tiny.yaml" --out "$work/interrupted" --set mapping.asynchronous=true --set synthetic.frames=40 \
  > "$work/interrupted.log" 2>&1 &
pid=$! waited=0
while [ "$(poses_in "$work/interrupted/trajectory.txt")" -lt 5 ] && [ $waited -lt 1200 ]; do sleep 0.5; waited=$((waited + 1)); done
kill -INT $pid
wait $pid
status=$?
[ $status = 130 ] || fail "an interrupted asynchronous run exited with $status, expected 130: $(tail -2 "$work/interrupted.log")"
grep -q '"interrupted": true' "$work/interrupted/metrics.json" || fail "metrics.json of an interrupted run says it was not"
[ -s "$work/interrupted/checkpoint/map.yaml" ] && [ -s "$work/interrupted/mesh.ply" ] ||
  fail "an interrupted asynchronous run wrote no checkpoint or mesh"
frames=$(grep -o '"frames": [0-9]*' "$work/interrupted/metrics.json" | head -1 | cut -d' ' -f2)
[ "$(poses_in "$work/interrupted/trajectory.txt")" = "$frames" ] ||
  fail "the interrupted run's trajectory does not hold its $frames frames"
keyframes=$(grep -o '"keyframes": [0-9]*' "$work/interrupted/metrics.json" | cut -d' ' -f2)
[ "$(grep -o '^keyframes: [0-9]*' "$work/interrupted/checkpoint/map.yaml" | cut -d' ' -f2)" = "$keyframes" ] ||
  fail "the interrupted run's checkpoint does not hold its $keyframes keyframes (the queued ones were not mapped)"

finish "localisation and asynchronous mapping: all checks passed"
