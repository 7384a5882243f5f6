#!/bin/bash
# The slaim binary end to end on a tiny synthetic run: run writes every output, mesh and render
# work from its checkpoint, eval mesh reads what run wrote, and bad input fails with a message
# that names it. Usage: check_commands.sh SLAIM_BINARY WORK_DIR
set -u
slaim=$1
work=$2
rm -rf "$work" && mkdir -p "$work"
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
expect_file() { [ -s "$1" ] || fail "missing or empty: $1"; }
# Runs a command that must fail; its stderr must contain the given text.
expect_error() {
  local text=$1; shift
  if "$@" > "$work/out.txt" 2> "$work/err.txt"; then fail "succeeded but should not: $*"; return; fi
  grep -qF -- "$text" "$work/err.txt" || fail "'$*' did not say '$text': $(cat "$work/err.txt")"
}

cat > "$work/tiny.yaml" <<'YAML'
dataset: {type: synthetic, path: .}
synthetic: {width: 48, height: 36, frames: 4}
scene: {box_min: [-2.1, -1.6, -0.1], box_max: [2.1, 1.6, 2.7], cell_size: 0.05}
field: {log2_table_size: 12}
loss: {sigma: 0.02, lambda_kl: 1.0}
render: {grid_resolution: 32}
tracking: {iterations: 2, rays: 128, pyramid_level: 1}
mapping: {keyframe_interval: 2, interval: 2, rays: 256, first_frame_iterations: 40, local_iterations: 2,
          global_iterations: 2, pyramid_level: 1}
output: {mesh_voxel_size: 0.08, views: 2, view_width: 24}
YAML

run="$work/run"
"$slaim" run "$work/tiny.yaml" --out "$run" > "$work/run.txt" 2>&1 || fail "slaim run: $(tail -3 "$work/run.txt")"
for f in trajectory.txt keyframes.txt config.yaml metrics.json mesh.ply trajectory.png camera.yaml groundtruth.txt \
         checkpoint/map.yaml checkpoint/parameters.bin checkpoint/occupancy.bin views/view_0.png views/view_2.png; do
  expect_file "$run/$f"
done
[ "$(grep -vc '^#' "$run/trajectory.txt")" = 4 ] || fail "trajectory.txt should hold 4 poses"
grep -q '"rmse_m"' "$run/metrics.json" || fail "metrics.json has no ATE"

"$slaim" mesh "$run/checkpoint" --out "$work/restored.ply" > "$work/mesh.txt" 2>&1 || fail "slaim mesh: $(cat "$work/mesh.txt")"
expect_file "$work/restored.ply"

"$slaim" render "$run/checkpoint" --out "$work/render" --width 24 > "$work/render.txt" 2>&1 ||
  fail "slaim render: $(cat "$work/render.txt")"
for f in colour_keyframe_0.png depth_keyframe_0.png colour_keyframe_2.png depth_keyframe_2.png; do expect_file "$work/render/$f"; done
"$slaim" render "$run/checkpoint" --out "$work/render_pose" --width 24 --pose "0 0 1 0 0 0 1" > /dev/null 2>&1 ||
  fail "slaim render --pose"
expect_file "$work/render_pose/colour_pose.png"

"$slaim" eval mesh "$run/mesh.ply" "$run/ground_truth_mesh.ply" --poses "$run/groundtruth.txt" --camera "$run/camera.yaml" \
  --cull-gt --samples 2000 --json > "$work/eval.json" 2>&1 || fail "slaim eval mesh: $(cat "$work/eval.json")"
grep -q '"accuracy_m"' "$work/eval.json" || fail "eval mesh printed no accuracy"

expect_error "$work/nothing" "$slaim" mesh "$work/nothing"
expect_error "$work/nothing" "$slaim" render "$work/nothing"
expect_error "expected 7 numbers" "$slaim" render "$run/checkpoint" --pose "1 2"
expect_error "is not a keyframe" "$slaim" render "$run/checkpoint" --keyframe 1
expect_error "tracking.iteratons" "$slaim" run "$work/tiny.yaml" --out "$work/bad" --set tracking.iteratons=3
expect_error "missing.yaml" "$slaim" run "$work/missing.yaml" --out "$work/bad"

if [ "$failures" -ne 0 ]; then echo "$failures failure(s)"; exit 1; fi
echo "all command checks passed"
