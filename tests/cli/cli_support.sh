# shellcheck shell=bash disable=SC2034
# Shared by the CLI test scripts (sourced): the binary and a fresh work folder from the
# arguments, and failure counting. Usage in a script: source cli_support.sh "$@"
set -u
slaim=$1
work=$2
rm -rf "$work" && mkdir -p "$work"
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
# Runs a command that must fail; its stderr must contain the given text.
expect_error() {
  local text=$1; shift
  if "$@" > "$work/out.txt" 2> "$work/err.txt"; then fail "succeeded but should not: $*"; return; fi
  grep -qF -- "$text" "$work/err.txt" || fail "'$*' did not say '$text': $(cat "$work/err.txt")"
}
# Ends the script: non-zero when any check failed.
finish() {
  if [ "$failures" -ne 0 ]; then
    echo "$failures failure(s)"
    exit 1
  fi
  echo "$1"
}
