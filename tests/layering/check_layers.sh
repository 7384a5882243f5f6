#!/usr/bin/env bash
# Every header and source of a layer includes slaim headers of its own layer and the layers
# below it only (README, Layout): core types < gpu < field, loss < render < slam < io < eval.
set -euo pipefail
root="${1:?usage: check_layers.sh REPO_ROOT}"
cd "$root"

allowed_for() {
  case "$1" in
    core) echo "core" ;;
    gpu) echo "core gpu shaders" ;;
    field) echo "core gpu shaders field" ;;
    loss) echo "core gpu shaders loss" ;;
    render) echo "core gpu shaders field loss render" ;;
    slam) echo "core gpu shaders field loss render slam" ;;
    io) echo "core gpu shaders field loss render slam io" ;;
    eval) echo "core gpu shaders field loss render slam io eval" ;;
  esac
}

# The layer of an included path such as slaim/render/renderer.hpp or slaim/frame.hpp.
layer_of_include() {
  local path="${1#slaim/}"
  case "$path" in
    */*) echo "${path%%/*}" ;;
    *) echo core ;;
  esac
}

failures=0
checked=0
for layer in core gpu field loss render slam io eval; do
  if [ "$layer" = core ]; then
    files=$(find include/slaim -maxdepth 1 -name '*.hpp'; find src -maxdepth 1 -name '*.cpp')
  else
    files=$(find "include/slaim/$layer" "src/$layer" -name '*.hpp' -o -name '*.cpp' -o -name '*.h' 2>/dev/null || true)
  fi
  allowed=" $(allowed_for "$layer") "
  for file in $files; do
    checked=$((checked + 1))
    while IFS= read -r include; do
      [ -n "$include" ] || continue
      [ "$include" = slaim/version.hpp ] && continue
      target=$(layer_of_include "$include")
      if [[ "$allowed" != *" $target "* ]]; then
        echo "$file: layer '$layer' includes $include (layer '$target')"
        failures=$((failures + 1))
      fi
    done < <(sed -n 's/^#include "\(slaim\/[^"]*\)".*/\1/p' "$file")
  done
done
echo "checked $checked files"
if [ "$failures" -gt 0 ]; then
  echo "$failures include(s) reach a layer above their own"
  exit 1
fi
echo "layering holds"
