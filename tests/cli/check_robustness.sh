#!/bin/bash
# tools/robustness.sh on a tiny synthetic sequence: one table row per config and mode with an
# ATE per stride, and a run that fails shows as failed and makes the script exit non-zero.
# Usage: check_robustness.sh SLAIM_BINARY WORK_DIR
source "$(dirname "$0")/cli_support.sh" "$@"
robustness="$(dirname "$0")/../../tools/robustness.sh"

sequence="$work/sequence"
"$slaim" synth --out "$sequence" --width 48 --height 36 --frames 6 > /dev/null 2>&1 || fail "slaim synth"
mv "$sequence/rgb" "$sequence/colour"  # a plain folder dataset: colour/, depth/, camera.yaml, groundtruth.txt
cat > "$work/tiny.yaml" <<'YAML'
dataset: {type: folder}
scene: {box_min: [-2.1, -1.6, -0.1], box_max: [2.1, 1.6, 2.7], cell_size: 0.05}
field: {log2_table_size: 12}
loss: {sigma: 0.02, lambda_kl: 1.0}
render: {grid_resolution: 32}
tracking: {iterations: 2, rays: 128, pyramid_level: 1}
mapping: {keyframe_interval: 2, interval: 2, rays: 256, first_frame_iterations: 20, local_iterations: 2,
          global_iterations: 2, pyramid_level: 1}
output: {mesh_voxel_size: 0.2}
YAML

table="$work/good/robustness.md"
bash "$robustness" --binary "$slaim" --data "$sequence" --out "$work/good" --configs "$work/tiny.yaml" \
  --strides 1,2 --modes pyramid,mg --max-frames 3 --jobs 2 > "$work/good.txt" 2>&1 ||
  fail "robustness.sh on runs that succeed: $(tail -3 "$work/good.txt")"
grep -qF "| config | coarse_to_fine | stride 1 | stride 2 |" "$table" || fail "$table has no header of the strides asked for"
for mode in pyramid max_grid; do
  grep -qE "^\| tiny \| $mode \| [0-9.]+ cm \(0 lost / 3\) \| [0-9.]+ cm \(0 lost / 3\) \|$" "$table" ||
    fail "$table has no row of ATEs for $mode: $(cat "$table")"
done
[ "$(grep -c '^| tiny |' "$table")" = 2 ] || fail "$table should hold one row per mode"
ls "$work/good"/*.tmp > /dev/null 2>&1 && fail "robustness.sh left a temporary file beside its table"
grep -q "dataset.stride=2" "$work/good/runs/tiny_pyramid_s2/command.txt" || fail "the stride-2 run was not run at stride 2"

# Reused runs are not run again: the table comes back the same without a new log.
rm "$work/good/runs/tiny_pyramid_s1/log.txt"
cp "$table" "$work/first_table.md"
bash "$robustness" --binary "$slaim" --data "$sequence" --out "$work/good" --configs "$work/tiny.yaml" \
  --strides 1,2 --modes pyramid,mg --max-frames 3 --reuse > "$work/reuse.txt" 2>&1 || fail "robustness.sh --reuse"
[ -e "$work/good/runs/tiny_pyramid_s1/log.txt" ] && fail "--reuse ran a finished run again"
cmp -s "$table" "$work/first_table.md" || fail "--reuse changed the table"

# A run that cannot start (a key out of range) is a failed cell, and the script exits non-zero.
bad="$work/bad/robustness.md"
if bash "$robustness" --binary "$slaim" --data "$sequence" --out "$work/bad" --configs "$work/tiny.yaml" \
  --strides 1 --modes none --max-frames 3 --set tracking.rays=0 > "$work/bad.txt" 2>&1; then
  fail "robustness.sh exited 0 although its run failed"
fi
grep -qE "^\| tiny \| none \| failed \(" "$bad" || fail "$bad does not show the failed run: $(cat "$bad" 2>/dev/null)"

# Bad options: one line naming the option, exit status 2.
for args in "--modes pyramid,fast" "--strides 0" "--jobs x"; do
  # shellcheck disable=SC2086
  bash "$robustness" --binary "$slaim" --data "$sequence" --out "$work/opts" $args > /dev/null 2> "$work/opt_err.txt"
  status=$?
  [ "$status" = 2 ] || fail "robustness.sh $args: exit status $status, expected 2"
  grep -qF -- "${args%% *}" "$work/opt_err.txt" || fail "robustness.sh $args did not name the option: $(cat "$work/opt_err.txt")"
done
finish "robustness.sh: table, reuse and failures as expected"
