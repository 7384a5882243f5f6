#!/usr/bin/env bash
# Runs the test suite on lavapipe with the validation layer on. Tests labelled slow are
# left out unless SLAIM_TEST_SLOW=1.
set -euo pipefail
cd "$(dirname "$0")/../build"
args=(--output-on-failure -j"$(nproc)")
[ "${SLAIM_TEST_SLOW:-0}" = 1 ] || args+=(-LE slow)
ctest "${args[@]}"
