#!/bin/bash
# The slaim binary end to end on a tiny synthetic run: run writes every output, mesh and render
# work from its checkpoint, eval mesh reads what run wrote, and bad input fails with a message
# that names it. Usage: check_commands.sh SLAIM_BINARY WORK_DIR
source "$(dirname "$0")/cli_support.sh" "$@"
expect_file() { [ -s "$1" ] || fail "missing or empty: $1"; }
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
"$slaim" run "$work/tiny.yaml" --out "$run" --set mapping.first_frame_iterations=150 \
  --set output.guided_quality_views=true --set output.kernel_profile=true > "$work/run.txt" 2>&1 ||
  fail "slaim run: $(tail -3 "$work/run.txt")"
for f in trajectory.txt keyframes.txt config.yaml metrics.json mesh.ply trajectory.png camera.yaml groundtruth.txt \
         checkpoint/map.yaml checkpoint/parameters.bin checkpoint/occupancy.bin views/view_0.png views/view_2.png; do
  expect_file "$run/$f"
done
[ "$(grep -vc '^#' "$run/trajectory.txt")" = 4 ] || fail "trajectory.txt should hold 4 poses"
grep -q '"rmse_m"' "$run/metrics.json" || fail "metrics.json has no ATE"
grep -q '"mapping": "sequential"' "$run/metrics.json" || fail "metrics.json does not say the run mapped sequentially"
grep -q '"latency_s": {"mean"' "$run/metrics.json" || fail "metrics.json has no latency"
grep -q '"tracking_lost": {"count": 0, "frames": \[\]}' "$run/metrics.json" || fail "metrics.json of a tracked run lists lost frames"
grep -q 'mesh (voxel 0.08 m, .*faces' "$work/run.txt" || fail "slaim run showed no mesh progress: $(tail -3 "$work/run.txt")"
# Frames 1 and 3 were not keyframes (every second frame is). Measured: 13.6 dB and 0.65 m (the
# view renderer's depth stops short at density in front of the surfaces); an all-black or
# all-white rendering scores 5.1-5.6 dB, one without depth has no depth error at all.
expect_view_quality "$run/metrics.json" "1, 3" 10 1.0
grep -q "non-keyframe views: PSNR" "$work/run.txt" || fail "slaim run printed no view quality"
guided=$(view_quality_value "$run/metrics.json" guided_colour_psnr_db)
awk -v p="$guided" 'BEGIN { exit !(p != "" && p + 0 > 10) }' || fail "guided view colour PSNR '$guided' dB is not above 10"
grep -q "guided by the input's depth: " "$work/run.txt" || fail "slaim run printed no guided view quality"
grep -q '"frame_read_wait_s": [0-9]' "$run/metrics.json" || fail "metrics.json has no frame_read_wait_s"
grep -q '"kernel_profile": {"frames": 4, "phases": \[' "$run/metrics.json" || fail "metrics.json has no kernel_profile"
for phase in "first frame mapping" tracking "local BA" "global BA" "frame pyramid"; do
  grep -q "{\"phase\": \"$phase\", \"submissions\": [1-9]" "$run/metrics.json" || fail "kernel_profile has no phase '$phase'"
done
grep -q '{"kernel": "field_encode_backward_[a-z]*", "ms": [0-9]' "$run/metrics.json" || fail "kernel_profile has no hash-grid backward"

"$slaim" mesh "$run/checkpoint" --out "$work/restored.ply" > "$work/mesh.txt" 2>&1 || fail "slaim mesh: $(cat "$work/mesh.txt")"
expect_file "$work/restored.ply"
grep -q 'mesh (voxel .* density 100 %' "$work/mesh.txt" || fail "slaim mesh showed no progress: $(cat "$work/mesh.txt")"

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
expect_error "mapping.final_global_steps (1) needs global BA iterations" "$slaim" run "$work/tiny.yaml" --out "$run" \
  --overwrite --set mapping.final_global_steps=1 --set mapping.global_iterations=0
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
grep -q '"final_global_ba": {"steps": 0, "seconds": 0, "first_loss": null' "$run/metrics.json" ||
  fail "a run without mapping.final_global_steps reports final global BA: $(grep final_global_ba "$run/metrics.json")"
"$slaim" run "$work/tiny.yaml" --out "$work/final_ba" --set output.views=0 --set output.quality_views=0 \
  --set mapping.final_global_steps=2 > "$work/final_ba.txt" 2>&1 ||
  fail "slaim run with mapping.final_global_steps=2: $(tail -3 "$work/final_ba.txt")"
grep -q '"final_global_ba": {"steps": 2, "seconds": [0-9.e-]*, "first_loss": {"rgb": [0-9]' "$work/final_ba/metrics.json" ||
  fail "metrics.json does not report 2 final global BA steps: $(grep final_global_ba "$work/final_ba/metrics.json")"
grep -q "then 2 final global BA steps in" "$work/final_ba.txt" || fail "slaim run did not say it ran the final global BA"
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

# ---- poses from the ground truth: every pose kept; a dataset without one named first ----
"$slaim" run "$work/tiny.yaml" --out "$work/known_poses" --set poses=ground_truth --set output.views=0 \
  --set output.quality_views=0 > "$work/known_poses.txt" 2>&1 || fail "slaim run with poses=ground_truth: $(tail -3 "$work/known_poses.txt")"
grep -q '"poses": "ground_truth"' "$work/known_poses/metrics.json" || fail "metrics.json does not say the poses were given"
grep -q '"poses": "tracked"' "$run/metrics.json" || fail "metrics.json of a tracked run does not say so"
grep -q "poses from the ground truth (ATE RMSE 0.00 cm)" "$work/known_poses.txt" ||
  fail "slaim run did not say its poses came from the ground truth: $(tail -1 "$work/known_poses.txt")"
known_rmse=$(grep -o '"rmse_m": [-0-9.e+]*' "$work/known_poses/metrics.json" | cut -d' ' -f2)
awk -v r="$known_rmse" 'BEGIN { exit !(r != "" && r + 0 < 1e-9) }' || fail "poses from the ground truth moved: ATE '$known_rmse' m"
untracked="$work/untracked"
cp -r "$sequence" "$untracked"
rm -f "$untracked/groundtruth.txt"
expect_error "poses: ground_truth needs a ground-truth trajectory" "$slaim" run "$work/tiny.yaml" --out "$work/no_truth" \
  --set poses=ground_truth --set dataset.type=folder --set "dataset.path=\"$untracked\"" --set dataset.max_frames=3
[ -e "$work/no_truth" ] && fail "a run refused for want of ground truth wrote its output folder"

# ---- depth gone after frame 0: frames are lost, and max_lost_frames in a row stop the run ----
lost_sequence="$work/lost_sequence"
"$slaim" synth --out "$lost_sequence" --width 48 --height 36 --frames 6 > /dev/null 2>&1 || fail "slaim synth"
mv "$lost_sequence/rgb" "$lost_sequence/colour"
# A view of nothing (from far behind the room, looking away from it) has no depth anywhere.
"$slaim" render "$run/checkpoint" --out "$work/nothing_seen" --width 48 --pose "0 0 -100 0 1 0 0" > /dev/null 2>&1 ||
  fail "slaim render of an empty view"
for depth in $(ls "$lost_sequence"/depth/*.png | tail -n +2); do cp "$work/nothing_seen/depth_pose.png" "$depth"; done
lost="$work/lost"
expect_error "tracking lost for 3 frames in a row (tracking.max_lost_frames)" "$slaim" run "$work/tiny.yaml" --out "$lost" \
  --set dataset.type=folder --set "dataset.path=\"$lost_sequence\"" --set tracking.max_lost_frames=3
grep -q "tracking.min_depth_fraction" "$work/err.txt" || fail "the lost-tracking error does not name tracking.min_depth_fraction"
grep -q "tracking lost (too little depth)" "$work/err.txt" || fail "the progress line did not say tracking was lost"
grep -q '"tracking_lost": {"count": 3, "frames": \[1, 2, 3\]}' "$lost/metrics.json" ||
  fail "metrics.json does not list lost frames 1-3: $(grep tracking_lost "$lost/metrics.json")"
grep -q '"error": "frame 3: tracking lost' "$lost/metrics.json" || fail "metrics.json names no lost-tracking error"
[ "$(grep -vc '^#' "$lost/trajectory.txt")" = 3 ] || fail "trajectory.txt should keep the 3 frames before the stop"
expect_file "$lost/checkpoint/map.yaml"
"$slaim" run "$work/tiny.yaml" --out "$work/lost_never_stops" --set dataset.type=folder \
  --set "dataset.path=\"$lost_sequence\"" --set tracking.max_lost_frames=0 > "$work/never.txt" 2>&1 ||
  fail "tracking.max_lost_frames=0 stopped the run: $(tail -2 "$work/never.txt")"
grep -q '"tracking_lost": {"count": 5, "frames": \[1, 2, 3, 4, 5\]}' "$work/lost_never_stops/metrics.json" ||
  fail "metrics.json of a run that never stops does not list lost frames 1-5"

# ---- sizes beyond the device's limits name the setting and the limit ----
expect_error "field.log2_table_size 24" "$slaim" run "$work/tiny.yaml" --out "$work/huge_table" \
  --set field.log2_table_size=24 --set scene.cell_size=0.002
grep -q "maxStorageBufferRange\|maxTexelBufferElements\|device-local memory" "$work/err.txt" ||
  fail "a hash grid too large does not name the device limit: $(cat "$work/err.txt")"
expect_error "render.max_samples_per_ray (4096)" "$slaim" run "$work/tiny.yaml" --out "$work/huge_samples" \
  --set render.max_samples_per_ray=4096 --set mapping.rays=1048576

# ---- bad input, one case per parser: a one-line error naming the file and what was expected ----
# Runs a command that must fail with one line on stderr naming `text`.
expect_one_line_error() {
  expect_error "$@"
  [ "$(wc -l < "$work/err.txt")" = 1 ] || fail "'${*:2}' printed more than one line: $(cat "$work/err.txt")"
}
bad="$work/bad_input"
mkdir -p "$bad"
printf 'dataset: {type: synthetic, path: "a\\\x01b"}\n' > "$bad/escape.yaml"  # a control character after a backslash
expect_one_line_error "$bad/escape.yaml:1: invalid YAML" "$slaim" run "$bad/escape.yaml" --out "$work/bad"
grep -qF 'character: \x01' "$work/err.txt" || fail "the control character of a bad config was not escaped: $(cat "$work/err.txt")"
printf 'ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n' \
  > "$bad/truncated.ply"
expect_one_line_error "$bad/truncated.ply" "$slaim" eval mesh "$bad/truncated.ply" "$run/mesh.ply"
printf '1.0 2 3\n' > "$bad/short.txt"
expect_one_line_error "$bad/short.txt:1: expected 'timestamp tx ty tz qx qy qz qw'" "$slaim" eval ate "$bad/short.txt" \
  "$run/groundtruth.txt"
printf 'fx: 1\nfy: 1\ncx: 1\ncy: 1\nwidth: 4\nheight: 4\ndepth_scale: 1\nlens: wide\n' > "$bad/camera.yaml"
expect_one_line_error "$bad/camera.yaml: unknown key 'lens'" "$slaim" eval mesh "$run/mesh.ply" "$run/mesh.ply" \
  --poses "$run/groundtruth.txt" --camera "$bad/camera.yaml"
cp -r "$run/checkpoint" "$bad/checkpoint"
sed -i 's/^grid_resolution: .*/grid_resolution: many/' "$bad/checkpoint/map.yaml"
expect_one_line_error "map.yaml: key 'grid_resolution' is not a number" "$slaim" mesh "$bad/checkpoint" --out "$work/bad.ply"
cp -r "$run/checkpoint" "$bad/checkpoint_keyframes"
echo "0 0 1 0 0" >> "$bad/checkpoint_keyframes/keyframes.txt"
expect_one_line_error "keyframes.txt:" "$slaim" mesh "$bad/checkpoint_keyframes" --out "$work/bad.ply"
tum="$work/tum_bad_list"
"$slaim" synth --out "$tum" --width 48 --height 36 --frames 3 > /dev/null 2>&1 || fail "slaim synth"
echo "not-a-time rgb/missing.png" >> "$tum/rgb.txt"
expect_one_line_error "rgb.txt:7: expected 'timestamp filename'" "$slaim" run "$work/tiny.yaml" --out "$work/bad_list_out" \
  --set dataset.type=tum --set "dataset.path=\"$tum\"" --set dataset.camera=fr1
[ -e "$work/bad_list_out" ] && fail "a run stopped by a bad dataset list wrote its output folder"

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

finish "all command checks passed"
