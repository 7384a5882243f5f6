#!/bin/bash
# `slaim bench render --profile` under the validation layer: every iteration kind lists its
# kernels' device times, the times fit inside the iteration, and the phase counts and the
# slowest first use are reported. Usage: check_bench.sh SLAIM_BINARY WORK_DIR
source "$(dirname "$0")/cli_support.sh" "$@"

"$slaim" --validation bench render --repetitions 1 --profile > "$work/bench.json" 2> "$work/bench.txt" ||
  fail "slaim bench render --profile: $(tail -3 "$work/bench.txt")"
grep -qi "validation" "$work/bench.txt" && fail "validation messages: $(grep -i validation "$work/bench.txt" | head -3)"
# The stderr table's total device time of row $1 is positive and fits inside the wall time of
# its JSON line $2 (the wall time around it is not bounded: host overhead varies, under
# sanitizers most).
check_device_time() {
  local device wall
  device=$(grep "^$1: " "$work/bench.txt" | sed 's/.*: \([0-9.]*\) ms.*/\1/')
  wall=$(sed 's/.*"ms": \([0-9.]*\), "host_batch_ms".*/\1/' <<< "$2")
  awk -v d="$device" -v w="$wall" 'BEGIN { exit !(d > 0 && d <= 1.05 * w + 0.5) }' ||
    fail "$1: device time $device ms against wall time $wall ms"
}
for row in tracking_gpl0 tracking_gpl2_level2 mapping mapping_level2 mapping_decoders_fixed tracking_64_rays mapping_64_rays; do
  line=$(grep "\"iteration\": \"$row\"" "$work/bench.json")
  [ -n "$line" ] || { fail "no row $row"; continue; }
  # The decoders' kernels encode their own inputs. Tracking holds the decoders fixed: its forward
  # pass keeps only the ReLU masks, and its backward pass goes on through the encoding.
  field_kernels=(field_mlp_forward field_mlp_backward field_mlp_backward_inputs 'field_encode_backward_[a-z]*')
  [[ $row == tracking* ]] && field_kernels=(field_mlp_forward_masks field_mlp_backward_masks)
  # Decoders fixed under a trained hash grid: the masks forward, a backward to the features, and
  # no weight gradients.
  if [[ $row == mapping_decoders_fixed ]]; then
    field_kernels=(field_mlp_forward_masks field_mlp_backward_masks_features 'field_encode_backward_[a-z]*')
    grep -q '"kernel": "field_weight_grad"' <<< "$line" && fail "$row: weight gradients under fixed decoders"
  fi
  for kernel in "${field_kernels[@]}" composite_forward patch_loss adam; do
    grep -q "{\"kernel\": \"$kernel\", \"ms\": [0-9.]*, \"dispatches\": [1-9]" <<< "$line" || fail "$row: no profile entry for $kernel"
  done
  check_device_time "$row" "$line"
done
# A view batch: the forward pass that keeps nothing, compositing, and no loss or backward kernels.
line=$(grep '"iteration": "view"' "$work/bench.json")
if [ -z "$line" ]; then
  fail "no row view"
else
  for kernel in field_mlp_forward_colour composite_forward march_write; do
    grep -q "{\"kernel\": \"$kernel\", \"ms\": [0-9.]*, \"dispatches\": [1-9]" <<< "$line" || fail "view: no profile entry for $kernel"
  done
  for kernel in field_mlp_forward_masks patch_loss composite_backward 'field_mlp_backward[a-z_]*' adam; do
    grep -q "\"kernel\": \"$kernel\"" <<< "$line" && fail "view: $kernel ran"
  done
  check_device_time view "$line"
fi
grep -q "\"phase\": \"tracking\", \"iterations\": [0-9]*, \"submissions\": [1-9]" "$work/bench.json" || fail "no tracking phase counts"
grep -q "\"phase\": \"mapping step (local + global BA)\"" "$work/bench.json" || fail "no mapping phase counts"
grep -q "\"slowest_first_use\": {\"kernel\": \"[a-z_]*\", \"ms\": [0-9.]*" "$work/bench.json" || fail "no slowest first use"
# The five slowest first uses, slowest first: the one above leads them.
slowest=$(sed -n 's/.*"slowest_first_use": {"kernel": "\([a-z_0-9]*\)".*/\1/p' "$work/bench.json")
grep -q "\"slowest_first_uses\": \[{\"kernel\": \"$slowest\", \"ms\": [0-9.-]*}\(, {\"kernel\": \"[a-z_0-9]*\", \"ms\": [0-9.-]*}\)\{4\}\]" "$work/bench.json" ||
  fail "no list of the slowest first uses led by $slowest"

finish "all bench checks passed"
