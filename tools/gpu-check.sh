#!/usr/bin/env bash
# One pass on a machine with a GPU, in under 10 minutes: installs the Vulkan loader and tools,
# builds, runs the test suite on the GPU's Vulkan driver, `slaim bench render --profile` on the
# GPU and on lavapipe, and the first 30 frames of the shared TUM subset at the TUM settings on
# both, then prints the GPU's figures next to lavapipe's. Results stay in $OUT (default
# gpu-check/ in the source tree).
#   tools/gpu-check.sh [TUM_SUBSET_FOLDER]      (default ../shared/data/tum_fr1_xyz_150)
# SLAIM_GPU_ICD names the GPU's driver manifest when the script cannot find it;
# SLAIM_CHECK_ICD names the manifest to use as "GPU" without looking (lavapipe's, to try the
# script on a machine without a GPU).
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${OUT:-$root/gpu-check}"
tum="${1:-$root/../shared/data/tum_fr1_xyz_150}"
mkdir -p "$out"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
started=$(date +%s)
step() { echo "== $* ($(($(date +%s) - started)) s)"; }

step "install"
"$root/tools/setup-debian.sh" > "$out/setup.log" 2>&1 || { tail -5 "$out/setup.log"; exit 1; }
command -v vulkaninfo > /dev/null || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq vulkan-tools >> "$out/setup.log" 2>&1

lavapipe_icd=$(ls /usr/share/vulkan/icd.d/lvp_icd*.json 2>/dev/null | head -1)
# The GPU's manifest: the first one that is not lavapipe's and whose driver the loader opens.
# Containers that carry NVIDIA's driver without its manifest get one written for it.
find_gpu_icd() {
  local candidates=()
  [ -n "${SLAIM_GPU_ICD:-}" ] && candidates+=("$SLAIM_GPU_ICD")
  for f in /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json; do
    [ -e "$f" ] && [ "$f" != "$lavapipe_icd" ] && candidates+=("$f")
  done
  if ldconfig -p 2>/dev/null | grep -q libGLX_nvidia.so.0; then
    printf '{"file_format_version": "1.0.0", "ICD": {"library_path": "libGLX_nvidia.so.0", "api_version": "1.3"}}\n' \
      > "$out/nvidia_icd.json"
    candidates+=("$out/nvidia_icd.json")
  fi
  for f in "${candidates[@]}"; do
    if VK_DRIVER_FILES="$f" VK_ICD_FILENAMES="$f" "$root/build/slaim" devices 2>/dev/null | grep -q "(.*GPU"; then
      echo "$f"
      return 0
    fi
  done
  return 1
}

step "build"
"$root/tools/build.sh" > "$out/build.log" 2>&1 || { tail -20 "$out/build.log"; exit 1; }
gpu_icd="${SLAIM_CHECK_ICD:-}"
[ -n "$gpu_icd" ] || gpu_icd=$(find_gpu_icd) || { echo "no GPU driver found; slaim devices says:"; "$root/build/slaim" devices; exit 1; }
on_gpu=(env VK_DRIVER_FILES="$gpu_icd" VK_ICD_FILENAMES="$gpu_icd")
on_lavapipe=(env VK_DRIVER_FILES="$lavapipe_icd" VK_ICD_FILENAMES="$lavapipe_icd")
"${on_gpu[@]}" "$root/build/slaim" devices | tee "$out/devices.txt"

step "tests on the GPU ($gpu_icd)"
# A second build tree whose tests run on the GPU's driver, with the validation layer as always.
cmake -S "$root" -B "$root/build-gpu" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSLAIM_TEST_ICD="$gpu_icd" \
  > "$out/build-gpu.log" 2>&1 && cmake --build "$root/build-gpu" -j"$(nproc)" >> "$out/build-gpu.log" 2>&1 ||
  { tail -20 "$out/build-gpu.log"; exit 1; }
(cd "$root/build-gpu" && timeout 300 ctest --output-on-failure -j"$(nproc)" -LE slow) > "$out/tests-gpu.log" 2>&1
tests_status=$?
grep -E "tests passed|tests failed|The following tests" -A30 "$out/tests-gpu.log" | head -40

step "bench render --profile"
"${on_gpu[@]}" "$root/build/slaim" bench render --profile --repetitions 5 > "$out/bench-gpu.json" 2> "$out/bench-gpu.txt"
"${on_lavapipe[@]}" "$root/build/slaim" bench render --profile --repetitions 2 > "$out/bench-lavapipe.json" \
  2> "$out/bench-lavapipe.txt"

row_ms() {  # json iteration -> wall ms
  grep "\"iteration\": \"$2\"" "$1" | sed 's/.*"ms": \([0-9.]*\), "host_batch_ms".*/\1/'
}
tum_frames=30
run_tum() {  # name driver... -> metrics.json in $out/tum-name
  local name=$1; shift
  rm -rf "$out/tum-$name"
  timeout "$1" "${@:2}" "$root/build/slaim" run "$root/configs/tum/fr1_xyz.yaml" --set dataset.path="$tum" \
    --set dataset.max_frames=$tum_frames --set output.views=0 --set output.quality_views=0 \
    --set output.kernel_profile=true --out "$out/tum-$name" \
    > "$out/tum-$name.log" 2>&1
}
metric() { grep -o "\"$2\": [0-9.eE+-]*" "$1" 2>/dev/null | head -1 | sed 's/.*: //'; }
if [ -f "$tum/rgb.txt" ]; then
  step "first $tum_frames TUM frames on the GPU"
  run_tum gpu 300 "${on_gpu[@]}"
  step "first $tum_frames TUM frames on lavapipe (stopped after 150 s)"
  run_tum lavapipe 150 "${on_lavapipe[@]}"
else
  echo "no TUM subset at $tum: the TUM runs are skipped"
fi

step "figures"
printf '%-28s %14s %14s\n' "" "GPU" "lavapipe"
for row in tracking_gpl0 tracking_gpl2_level2 mapping mapping_level2 mapping_decoders_fixed tracking_64_rays mapping_64_rays view; do
  printf '%-28s %11s ms %11s ms\n' "bench $row" "$(row_ms "$out/bench-gpu.json" $row)" \
    "$(row_ms "$out/bench-lavapipe.json" $row)"
done
slowest_first_use() { grep -o '"slowest_first_use": {"kernel": "[a-z_0-9]*", "ms": [0-9.-]*' "$1" 2>/dev/null | sed 's/.*"kernel": "\([^"]*\)", "ms": \(.*\)/\2 ms (\1)/'; }
printf '%-28s %14s %14s\n' "slowest pipeline first use" "$(slowest_first_use "$out/bench-gpu.json")" \
  "$(slowest_first_use "$out/bench-lavapipe.json")"
for name in gpu lavapipe; do
  m="$out/tum-$name/metrics.json"
  if [ -f "$m" ]; then
    echo "TUM $tum_frames frames, $name: fps $(metric "$m" fps), tracking $(metric "$m" tracking_per_frame_s) s/frame," \
      "mapping $(metric "$m" mapping_per_frame_s) s/frame, ATE rmse $(metric "$m" rmse_m) m"
    echo "  device time per phase (metrics.json kernel_profile):"
    grep -o '{"phase": "[^"]*", "submissions": [0-9]*, "device_ms": [0-9.eE+-]*, "device_ms_per_frame": [0-9.eE+-]*' "$m" |
      sed 's/{"phase": "\([^"]*\)", "submissions": \([0-9]*\), "device_ms": \([0-9.eE+-]*\), "device_ms_per_frame": \([0-9.eE+-]*\)/    \1: \3 ms in \2 submissions, \4 ms a frame/'
  elif [ -f "$out/tum-$name.log" ]; then
    echo "TUM $tum_frames frames, $name: no metrics.json (stopped or failed): $(tail -c 300 "$out/tum-$name.log" | tr '\r' '\n' | tail -2)"
  fi
done
echo "GPU kernel profile (mapping):"
sed -n '/^mapping: /,/^mapping_level2/p' "$out/bench-gpu.txt" | head -14
echo "lavapipe kernel profile (mapping):"
sed -n '/^mapping: /,/^mapping_level2/p' "$out/bench-lavapipe.txt" | head -14
step "done"
exit $tests_status
