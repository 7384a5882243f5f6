#!/bin/bash
# `slaim eval basin` on a tiny synthetic room under the validation layer: the table comes out
# in markdown and JSON with a row per offset and a column per mode, the starts sit exactly at
# the asked offsets, a start at the ground truth converges, and bad arguments fail with a
# message naming them. Usage: check_basin.sh SLAIM_BINARY WORK_DIR
source "$(dirname "$0")/cli_support.sh" "$@"

cat > "$work/tiny.yaml" <<'YAML'
dataset: {type: synthetic, path: .}
synthetic: {width: 48, height: 36, frames: 4}
scene: {box_min: [-2.1, -1.6, -0.1], box_max: [2.1, 1.6, 2.7], cell_size: 0.05}
field: {log2_table_size: 12}
loss: {sigma: 0.02, lambda_kl: 1.0}
render: {grid_resolution: 32}
tracking: {iterations: 3, rays: 128, pyramid_level: 1}
mapping: {rays: 256, first_frame_iterations: 40, local_iterations: 2, global_iterations: 4, pyramid_level: 1}
output: {mesh_voxel_size: 0.08}
YAML

table="$work/table/basin.md"
"$slaim" --validation eval basin "$work/tiny.yaml" --out "$table" --keyframes 0,2 --held-out 1,3 \
  --magnitudes 0:0,2:3 --perturbations 2 --fit-steps 2 > "$work/basin.txt" 2> "$work/basin_err.txt" ||
  fail "slaim eval basin: $(tail -3 "$work/basin_err.txt")"
grep -qi "validation" "$work/basin_err.txt" && fail "validation messages: $(grep -i validation "$work/basin_err.txt" | head -3)"
json="$work/table/basin.json"
[ -s "$table" ] && [ -s "$json" ] || fail "the markdown table or its JSON is missing"
ls "$work/table" | grep -q '\.tmp' && fail "a temporary file was left beside the table"
grep -q "^fit (pyramid): first frame .*after 2 steps over 2 keyframes" "$work/basin_err.txt" ||
  fail "the fit's loss was not printed: $(cat "$work/basin_err.txt")"
grep -qF "| start offset | pyramid | max_grid | none |" "$table" || fail "the table has no header of the three modes"
# Two held-out frames, two perturbations each: 4 starts per cell.
grep -qE '^\| 0 cm / 0 deg \| 4/4 \(100 %\)' "$table" || fail "a start at the ground truth did not converge: $(cat "$table")"
grep -qE '^\| 2 cm / 3 deg \|( [0-4]/4 \([0-9]+ %\), [0-9.]+ cm / [0-9.]+ deg \|){3}$' "$table" ||
  fail "the 2 cm / 3 deg row is not one cell per mode: $(cat "$table")"
grep -qF "within 1 cm and 1 deg" "$table" || fail "the table does not say what converged means"
[ "$(grep -c '"mode": "' "$json")" = $((2 * 3 + 8 * 3)) ] || fail "the JSON should hold 6 cells and 24 tracked starts"
# Every start of the 2 cm / 3 deg offset sits at exactly that offset.
starts=$(grep -o '"start_translation_m": [-0-9.e+]*, "start_rotation_deg": [-0-9.e+]*' "$json" |
  awk '{ t = $2 + 0; r = $4 + 0; if (t > 1e-4 || r > 1e-4) { n++; if ((t - 0.02)^2 > 1e-14 || (r - 3)^2 > 1e-8) bad++ } }
       END { print n + 0, bad + 0 }')
[ "$starts" = "12 0" ] || fail "offset starts (count, off their magnitude): '$starts', expected '12 0'"
grep -q '"converged": true' "$json" || fail "the JSON lists no converged start"
grep -q "basin.json written" "$work/basin.txt" || fail "the command did not say where it wrote"

# One fit shared by the modes: a start at the ground truth still converges in each.
shared="$work/shared/basin.md"
"$slaim" eval basin "$work/tiny.yaml" --out "$shared" --keyframes 0,2 --held-out 1 --magnitudes 0:0 \
  --perturbations 1 --fit-steps 1 --modes pyramid,none --fit-mode pyramid > "$work/shared.txt" 2>&1 ||
  fail "slaim eval basin --fit-mode: $(tail -3 "$work/shared.txt")"
grep -qF "one map fitted with mode pyramid" "$shared" || fail "the shared fit is not described: $(cat "$shared")"
grep -qE '^\| 0 cm / 0 deg \| 1/1 \(100 %\)[^|]*\| 1/1 \(100 %\)' "$shared" ||
  fail "a start at the ground truth did not converge on the shared map: $(cat "$shared")"
[ "$(grep -c '"mode": "' "$work/shared/basin.json")" = 4 ] || fail "the shared fit's JSON should hold 2 cells and 2 starts"
# The copies carry the fitted field: a map fitted for one iteration tracks from a far higher loss.
"$slaim" eval basin "$work/tiny.yaml" --out "$work/unfitted/basin.md" --keyframes 0,2 --held-out 1 --magnitudes 0:0 \
  --perturbations 1 --fit-steps 0 --modes pyramid,none --fit-mode pyramid --set mapping.first_frame_iterations=1 \
  > "$work/unfitted.txt" 2>&1 || fail "slaim eval basin unfitted: $(tail -3 "$work/unfitted.txt")"
first_loss() { grep -o '"mode": "none", "start_translation_m[^}]*"loss_first": [-0-9.e+]*' "$1" | grep -o '[-0-9.e+]*$'; }
awk -v fitted="$(first_loss "$work/shared/basin.json")" -v unfitted="$(first_loss "$work/unfitted/basin.json")" \
  'BEGIN { exit !(fitted != "" && unfitted != "" && fitted * 1.5 < unfitted * 1) }' ||
  fail "tracking on the copied map does not see the fit: first loss $(first_loss "$work/shared/basin.json") fitted, $(first_loss "$work/unfitted/basin.json") unfitted"

expect_error "--held-out 9: the sequence has 4 frames" "$slaim" eval basin "$work/tiny.yaml" --keyframes 0,2 --held-out 9 --out "$work/bad.md"
expect_error "--magnitudes: expected CM:DEG pairs" "$slaim" eval basin "$work/tiny.yaml" --magnitudes 2 --out "$work/bad.md"
expect_error "unknown coarse-to-fine mode 'mg'" "$slaim" eval basin "$work/tiny.yaml" --modes pyramid,mg --out "$work/bad.md"
expect_error "tracking.iteratons" "$slaim" eval basin "$work/tiny.yaml" --set tracking.iteratons=3 --out "$work/bad.md"
[ -e "$work/bad.md" ] && fail "a command that failed at start-up wrote a table"
finish "eval basin: OK"
