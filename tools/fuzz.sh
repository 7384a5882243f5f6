#!/usr/bin/env bash
# Fuzzes slaim's file parsers with libFuzzer (clang, AddressSanitizer, UBSan) in build-fuzz/.
#   tools/fuzz.sh [SECONDS] [TARGET...]   SECONDS per target (default 60); targets: config tum_list
#                                         trajectory ply camera checkpoint (default all)
# Each target starts from tests/fuzz/corpus/<target>/ (the seeds and every crash found so far);
# inputs that reach new code go to build-fuzz/corpus/<target>/, and a crashing, leaking or
# hanging input is saved into tests/fuzz/corpus/<target>/ as crash-<hash> (or leak-, timeout-),
# so the fuzz.<target> CTest of the normal build replays it. Exits 1 when any target failed.
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build-fuzz"
seconds="${1:-60}"
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(config tum_list trajectory ply camera checkpoint)
case "$seconds" in ''|*[!0-9]*) echo "usage: tools/fuzz.sh [SECONDS] [TARGET...]: SECONDS must be a whole number" >&2; exit 2 ;; esac

cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DSLAIM_FUZZ=ON -DSLAIM_BUILD_TESTS=OFF -DSLAIM_BUILD_APPS=OFF || exit 1
cmake --build "$build" -j"$(nproc)" --target "${targets[@]/#/fuzz_}" || exit 1

# Leak checking stays on (unlike tools/test.sh --asan): the parsers load no Vulkan driver, so
# every leak reported is slaim's.
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
failed=()
for target in "${targets[@]}"; do
  corpus="$root/tests/fuzz/corpus/$target"
  found="$build/corpus/$target"
  mkdir -p "$found"
  echo "== fuzz_$target for $seconds s"
  # An input gets 60 s (and is reported slow only past that): on a loaded machine an ordinary one
  # can be starved for seconds.
  if ! (cd "$build" && "$build/tests/fuzz/fuzz_$target" "$found" "$corpus" -max_total_time="$seconds" \
        -timeout=60 -report_slow_units=60 -rss_limit_mb=2048 -max_len=65536 -artifact_prefix="$corpus/" \
        -print_final_stats=1); then
    failed+=("$target")
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzzing found failures in: ${failed[*]} (reproducers in tests/fuzz/corpus/<target>/)" >&2
  exit 1
fi
echo "no failures in ${targets[*]} ($seconds s each)"
