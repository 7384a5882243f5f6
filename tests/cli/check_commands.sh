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
# The number after "KEY": in a file's "view_quality" object (the mean comes before the per-frame values).
view_quality_value() { grep -o '"view_quality": {.*' "$1" | grep -o "\"$2\": [-0-9.e+]*" | head -1 | cut -d' ' -f2; }
# Fails unless the view quality of metrics.json $1 lists frames $2, with a colour PSNR above
# $3 dB and a depth error below $4 m.
expect_view_quality() {
  grep -qF "\"view_quality\": {\"frames\": [$2]" "$1" || fail "$1: view_quality should list frames [$2]: $(grep view_quality "$1")"
  local psnr depth
  psnr=$(view_quality_value "$1" colour_psnr_db)
  depth=$(view_quality_value "$1" depth_l1_m)
  awk -v p="$psnr" -v floor="$3" 'BEGIN { exit !(p != "" && p + 0 > floor) }' ||
    fail "$1: view colour PSNR '$psnr' dB is not above $3"
  awk -v d="$depth" -v ceiling="$4" 'BEGIN { exit !(d != "" && d + 0 < ceiling) }' ||
    fail "$1: view depth L1 '$depth' m is not below $4"
}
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
# More first-frame iterations than the other runs: at 40 the tiny map renders about one flat
# colour, as far from the input as black is; at 150 its views are measurably better than that.
"$slaim" run "$work/tiny.yaml" --out "$run" --set mapping.first_frame_iterations=150 > "$work/run.txt" 2>&1 ||
  fail "slaim run: $(tail -3 "$work/run.txt")"
for f in trajectory.txt keyframes.txt config.yaml metrics.json mesh.ply trajectory.png camera.yaml groundtruth.txt \
         checkpoint/map.yaml checkpoint/parameters.bin checkpoint/occupancy.bin views/view_0.png views/view_2.png; do
  expect_file "$run/$f"
done
[ "$(grep -vc '^#' "$run/trajectory.txt")" = 4 ] || fail "trajectory.txt should hold 4 poses"
grep -q '"rmse_m"' "$run/metrics.json" || fail "metrics.json has no ATE"
# Frames 1 and 3 were not keyframes (every second frame is). Measured: 13.6 dB and 0.65 m (the
# view renderer's depth stops short at density in front of the surfaces); an all-black or
# all-white rendering scores 5.1-5.6 dB, one without depth has no depth error at all.
expect_view_quality "$run/metrics.json" "1, 3" 10 1.0
grep -q "non-keyframe views: PSNR" "$work/run.txt" || fail "slaim run printed no view quality"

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
expect_error "not in range 1 to 16384" "$slaim" render "$run/checkpoint" --width 0 --out "$work/bad"
expect_error "not in range 1 to 16384" "$slaim" render "$run/checkpoint" --width 100000000 --out "$work/bad"
expect_error "choose a larger voxel size" "$slaim" mesh "$run/checkpoint" --voxel-size 0.00001 --out "$work/bad.ply"
expect_error "expected a positive number, got '0'" "$slaim" mesh "$run/checkpoint" --voxel-size 0
expect_error "not in range 1 to 100000000" "$slaim" eval mesh "$run/mesh.ply" "$run/mesh.ply" --samples 100000000000
: > "$work/empty.txt"
expect_error "$work/empty.txt: no poses" "$slaim" eval ate "$work/empty.txt" "$run/groundtruth.txt"
expect_error "key 'tracking' is a section" "$slaim" run "$work/tiny.yaml" --out "$work/bad" --set tracking=5
# Without a driver every device command says what to install.
for command in devices "run $work/tiny.yaml --out $work/no_driver"; do
  # shellcheck disable=SC2086
  expect_error "no Vulkan 1.1 driver found" env VK_DRIVER_FILES=/nonexistent.json VK_ICD_FILENAMES=/nonexistent.json \
    "$slaim" $command
done
mkdir -p "$work/folder.ply"
expect_error "folder.ply: is a folder" "$slaim" mesh "$run/checkpoint" --out "$work/folder.ply"
[ -e "$work/folder.ply.tmp" ] && fail "a failed mesh write left folder.ply.tmp behind"

# ---- output folders: new or empty, unless --overwrite; nothing written before validation ----
config_sum=$(cksum < "$run/config.yaml")
expect_error "output folder is not empty" "$slaim" run "$work/tiny.yaml" --out "$run"
expect_error "tracking.iteratons" "$slaim" run "$work/tiny.yaml" --out "$run" --overwrite --set tracking.iteratons=3
[ "$(cksum < "$run/config.yaml")" = "$config_sum" ] || fail "a run that failed at start-up rewrote config.yaml"
touch "$run/views/view_999.png" "$run/notes.txt"
"$slaim" run "$work/tiny.yaml" --out "$run" --overwrite --set output.views=0 --set output.quality_views=0 \
  > "$work/overwrite.txt" 2>&1 ||
  fail "slaim run --overwrite: $(tail -3 "$work/overwrite.txt")"
[ -e "$run/views" ] && fail "--overwrite kept the earlier run's views/"
[ -e "$run/notes.txt" ] || fail "--overwrite removed a file slaim does not write"
expect_file "$run/metrics.json"
expect_file "$run/mesh.ply"
grep -q '"view_quality": null' "$run/metrics.json" || fail "output.quality_views=0 still measured the view quality"
"$slaim" run "$work/tiny.yaml" --out "$work/one_frame" --max-frames 1 --set output.views=0 > "$work/one_frame.txt" 2>&1 ||
  fail "slaim run --max-frames 1: $(tail -3 "$work/one_frame.txt")"
grep -q '"view_quality": {"frames": \[\]}' "$work/one_frame/metrics.json" ||
  fail "a run without non-keyframes should list no view-quality frames and no numbers: $(grep view_quality "$work/one_frame/metrics.json")"

# ---- a diverging run stops with an error and keeps only finite numbers ----
diverged="$work/diverged"
expect_error "non-finite" "$slaim" run "$work/tiny.yaml" --out "$diverged" --set mapping.network_learning_rate=1e30 \
  --set tracking.translation_learning_rate=1e30
grep -qi "nan\|inf" "$diverged/trajectory.txt" && fail "a diverging run wrote non-finite poses"
grep -q '"error": "frame' "$diverged/metrics.json" || fail "metrics.json of a diverging run names no error"
[ -e "$diverged/mesh.ply" ] && fail "a diverging run wrote a mesh of a non-finite map"
grep -q '"view_quality": null' "$diverged/metrics.json" || fail "a diverging run measured the view quality of a non-finite map"

# ---- a frame that cannot be decoded mid-run: an error, and everything before it kept ----
sequence="$work/sequence"
"$slaim" synth --out "$sequence" --width 48 --height 36 --frames 6 > /dev/null 2>&1 || fail "slaim synth"
mv "$sequence/rgb" "$sequence/colour"  # a plain folder dataset: colour/, depth/, camera.yaml
damaged=$(ls "$sequence"/colour/*.png | sed -n 4p)
size=$(stat -c %s "$damaged")
# Zeros over the image data, header and end intact: the loader's checks at start-up pass.
dd if=/dev/zero of="$damaged" bs=1 seek=60 count=$((size - 80)) conv=notrunc status=none
broken="$work/broken"
expect_error "$(basename "$damaged")" "$slaim" run "$work/tiny.yaml" --out "$broken" \
  --set dataset.type=folder --set "dataset.path=\"$sequence\""
grep -q '"error": "frame 3' "$broken/metrics.json" || fail "metrics.json does not name the frame that failed"
[ "$(grep -vc '^#' "$broken/trajectory.txt")" = 3 ] || fail "trajectory.txt should keep the 3 frames before the damaged one"
for f in checkpoint/map.yaml mesh.ply keyframes.txt; do expect_file "$broken/$f"; done
grep -q '"view_quality": {"frames": \[1\], "colour_psnr_db"' "$broken/metrics.json" ||
  fail "a run stopped by an error did not measure the view quality of frame 1"

# ---- depth read at a tenth of its scale: named before a map is built ----
sed 's/^scene: .*/scene: {cell_size: 0.05}/' "$work/tiny.yaml" > "$work/box_from_depth.yaml"
expect_error "dataset.depth_scale" "$slaim" run "$work/box_from_depth.yaml" --out "$work/far" --set dataset.type=folder \
  --set "dataset.path=\"$sequence\"" --set dataset.max_frames=3 --set dataset.depth_scale=500

# ---- Ctrl-C: the first one finishes the frame and writes everything; a second one aborts ----
sed 's/frames: 4/frames: 40/' "$work/tiny.yaml" > "$work/long.yaml"
poses_in() { if [ -s "$1" ]; then grep -vc '^#' "$1"; else echo 0; fi; }
interrupt_run() {  # interrupt_run OUT SIGNALS: starts a run, interrupts it once 5 poses are on disk
  "$slaim" run "$work/long.yaml" --out "$1" > "$1.log" 2>&1 &
  local pid=$! waited=0
  while [ "$(poses_in "$1/trajectory.txt")" -lt 5 ] && [ $waited -lt 600 ]; do sleep 0.5; waited=$((waited + 1)); done
  for _ in $(seq "$2"); do kill -INT $pid; sleep 0.2; done
  wait $pid
}
interrupt_run "$work/interrupted" 1
status=$?
[ $status = 130 ] || fail "an interrupted run exited with $status, expected 130: $(tail -2 "$work/interrupted.log")"
grep -q '"interrupted": true' "$work/interrupted/metrics.json" || fail "metrics.json of an interrupted run says it was not"
for f in checkpoint/map.yaml mesh.ply trajectory.png; do expect_file "$work/interrupted/$f"; done
grep -q '"colour_psnr_db"' "$work/interrupted/metrics.json" || fail "an interrupted run did not measure the view quality"
interrupt_run "$work/aborted" 2
status=$?
[ $status = 130 ] || fail "an aborted run exited with $status, expected 130"
grep -q "second interrupt" "$work/aborted.log" || fail "a second Ctrl-C did not say it aborts"

if [ "$failures" -ne 0 ]; then echo "$failures failure(s)"; exit 1; fi
echo "all command checks passed"
