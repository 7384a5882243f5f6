#!/usr/bin/env bash
# Runs the test suite on lavapipe with the validation layer on. Tests labelled slow are
# left out unless SLAIM_TEST_SLOW=1.
#   tools/test.sh           the build in build/ (tools/build.sh)
#   tools/test.sh --asan    configures and builds build-asan/ with AddressSanitizer and
#                           UndefinedBehaviorSanitizer, then runs the suite there; any report
#                           fails the test that caused it
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build"
if [ "${1:-}" = --asan ]; then
  build="$root/build-asan"
  flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS="$flags" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined"
  cmake --build "$build" -j"$(nproc)"
  # Leak checking is off: the Vulkan loader unloads lavapipe before the leak checker runs, so
  # what the driver keeps until exit is reported from an unknown module and cannot be told
  # from slaim's own. Vulkan objects are checked by the validation layer instead.
  export ASAN_OPTIONS="detect_leaks=0"
  export UBSAN_OPTIONS="print_stacktrace=1"
elif [ -n "${1:-}" ]; then
  echo "usage: tools/test.sh [--asan]" >&2
  exit 2
fi
cd "$build"
args=(--output-on-failure -j"$(nproc)")
[ "${SLAIM_TEST_SLOW:-0}" = 1 ] || args+=(-LE slow)
# A consumer project built against the instrumented library would need the sanitizer flags too.
[ "$build" = "$root/build" ] || args+=(-E '^install\.')
ctest "${args[@]}"
