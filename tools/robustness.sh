#!/usr/bin/env bash
# Frame skipping: runs `slaim run` on a TUM sequence keeping every s-th frame, for each stride,
# coarse-to-fine mode and config asked for, and writes one markdown table of the ATE (and the
# lost frames) of every run, read from its metrics.json. A run that exits non-zero, reports an
# error or has no ATE shows as failed in the table, and the script then exits non-zero.
#   tools/robustness.sh [options]
#     --data DIR          TUM folder (default: ../shared/data/tum_fr1_xyz_150)
#     --out DIR           runs go to DIR/runs/, the table to DIR/robustness.md (default: robustness_out)
#     --strides LIST      comma-separated (default: 1,2,5,10)
#     --modes LIST        pyramid, max_grid (or mg), none (default: pyramid,max_grid,none)
#     --configs LIST      YAML configs (default: configs/tum/fr1_xyz.yaml,configs/tum/authors_code.yaml)
#     --max-frames N      frames per run after striding (default: 0 = all)
#     --set KEY=VALUE     passed to every run (repeatable)
#     --binary PATH       slaim executable (default: build/slaim)
#     --jobs N            runs at once (default: 1)
#     --reuse             keep a finished run whose folder holds the same command line
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
data="$root/../shared/data/tum_fr1_xyz_150"
out="robustness_out"
strides="1,2,5,10"
modes="pyramid,max_grid,none"
configs="$root/configs/tum/fr1_xyz.yaml,$root/configs/tum/authors_code.yaml"
max_frames=0
binary="$root/build/slaim"
jobs=1
reuse=0
settings=()

fail_usage() {
  echo "tools/robustness.sh: $1 (see the header of tools/robustness.sh for the options)" >&2
  exit 2
}
while [ $# -gt 0 ]; do
  case "$1" in
    --data | --out | --strides | --modes | --configs | --max-frames | --set | --binary | --jobs)
      [ $# -ge 2 ] || fail_usage "$1 expects a value"
      case "$1" in
        --data) data="$2" ;;
        --out) out="$2" ;;
        --strides) strides="$2" ;;
        --modes) modes="$2" ;;
        --configs) configs="$2" ;;
        --max-frames) max_frames="$2" ;;
        --set) settings+=(--set "$2") ;;
        --binary) binary="$2" ;;
        --jobs) jobs="$2" ;;
      esac
      shift 2 ;;
    --reuse) reuse=1; shift ;;
    *) fail_usage "unknown option '$1'" ;;
  esac
done

is_count() { [[ "$1" =~ ^[0-9]+$ ]]; }
is_count "$max_frames" || fail_usage "--max-frames expects a whole number, got '$max_frames'"
is_count "$jobs" && [ "$jobs" -ge 1 ] || fail_usage "--jobs expects a whole number of at least 1, got '$jobs'"
[ -x "$binary" ] || fail_usage "--binary '$binary' is not an executable"
[ -d "$data" ] || fail_usage "--data '$data' is not a folder"
IFS=, read -r -a stride_list <<< "$strides"
IFS=, read -r -a mode_list <<< "$modes"
IFS=, read -r -a config_list <<< "$configs"
for s in "${stride_list[@]}"; do
  is_count "$s" && [ "$s" -ge 1 ] || fail_usage "--strides expects whole numbers of at least 1, got '$s'"
done
for i in "${!mode_list[@]}"; do
  case "${mode_list[$i]}" in
    pyramid | max_grid | none) ;;
    mg) mode_list[$i]=max_grid ;;
    *) fail_usage "--modes: '${mode_list[$i]}' is not pyramid, max_grid (mg) or none" ;;
  esac
done
for c in "${config_list[@]}"; do [ -f "$c" ] || fail_usage "--configs: '$c' is not a file"; done

mkdir -p "$out/runs"
config_name() { basename "$1" .yaml; }
run_dir() { echo "$out/runs/$(config_name "$1")_$2_s$3"; }

# One run; its exit status is kept in the run folder for the table.
run_one() {
  local config="$1" mode="$2" stride="$3" dir
  dir="$(run_dir "$config" "$mode" "$stride")"
  local command=("$binary" run "$config" --data "$data" --out "$dir" --overwrite
                 --set "coarse_to_fine=$mode" --set "dataset.stride=$stride"
                 --set output.views=0 --set output.quality_views=0 --set output.checkpoint=false
                 "${settings[@]}")
  [ "$max_frames" -gt 0 ] && command+=(--max-frames "$max_frames")
  local line
  line="$(printf '%q ' "${command[@]}")"
  if [ "$reuse" = 1 ] && [ -f "$dir/command.txt" ] && [ -f "$dir/exit_status" ] && [ -f "$dir/metrics.json" ] &&
     [ "$(cat "$dir/command.txt")" = "$line" ]; then
    echo "reusing $dir"
    return 0
  fi
  mkdir -p "$dir"
  rm -f "$dir/exit_status"
  echo "running $(config_name "$config") $mode stride $stride -> $dir"
  local status=0
  "${command[@]}" > "$dir/log.txt" 2>&1 || status=$?
  printf '%s' "$line" > "$dir/command.txt"
  echo "$status" > "$dir/exit_status"
}

running=0
for config in "${config_list[@]}"; do
  for mode in "${mode_list[@]}"; do
    for stride in "${stride_list[@]}"; do
      if [ "$running" -ge "$jobs" ]; then
        wait -n || true
        running=$((running - 1))
      fi
      run_one "$config" "$mode" "$stride" &
      running=$((running + 1))
    done
  done
done
wait

# The table, from each run's exit status and metrics.json; exits 1 when a run failed.
table="$out/robustness.md"
cells=()
for config in "${config_list[@]}"; do
  for mode in "${mode_list[@]}"; do
    for stride in "${stride_list[@]}"; do cells+=("$(config_name "$config")|$mode|$stride|$(run_dir "$config" "$mode" "$stride")"); done
  done
done
python3 - "$table" "$data" "$max_frames" "$binary" "$strides" "${settings[*]:-}" "${cells[@]}" <<'EOF'
import json, os, sys, tempfile

table_path, data, max_frames, binary, strides, settings, *cells = sys.argv[1:]
stride_list = strides.split(",")
rows, failed = {}, []
for cell in cells:
    config, mode, stride, run_dir = cell.split("|", 3)
    text = "failed"
    try:
        with open(os.path.join(run_dir, "exit_status")) as f:
            status = int(f.read().strip())
        metrics_path = os.path.join(run_dir, "metrics.json")
        if status != 0 and not os.path.exists(metrics_path):
            raise RuntimeError(f"exit status {status}, no metrics.json; see {run_dir}/log.txt")
        with open(metrics_path) as f:
            metrics = json.load(f)
        ate, error, lost = metrics.get("ate"), metrics.get("error"), metrics["tracking_lost"]["count"]
        if status != 0 or error or not ate or metrics.get("interrupted"):
            reason = error or (f"exit status {status}" if status else "no ATE")
            so_far = f", ATE so far {100 * ate['rmse_m']:.2f} cm" if ate else ""
            text = f"failed ({reason[:60]}{so_far})"
        else:
            text = f"{100 * ate['rmse_m']:.2f} cm ({lost} lost / {metrics['frames']})"
    except RuntimeError as e:
        text = f"failed ({e})"
    except (OSError, ValueError, KeyError, TypeError) as e:
        text = f"failed ({type(e).__name__}: {str(e)[:80]})"
    if text.startswith("failed"):
        failed.append(f"{config} {mode} stride {stride}")
    rows.setdefault((config, mode), {})[stride] = text.replace("|", "/")

lines = [
    f"ATE RMSE (lost frames / frames) on `{os.path.normpath(data)}` keeping every s-th frame"
    + (f", at most {max_frames} frames" if max_frames != "0" else "") + f"; `{binary}`"
    + (f", `{settings}`" if settings else "") + ".",
    "",
    "| config | coarse_to_fine | " + " | ".join(f"stride {s}" for s in stride_list) + " |",
    "|---|---|" + "---|" * len(stride_list),
]
for (config, mode), by_stride in rows.items():
    lines.append(f"| {config} | {mode} | " + " | ".join(by_stride.get(s, "") for s in stride_list) + " |")
directory = os.path.dirname(os.path.abspath(table_path))
with tempfile.NamedTemporaryFile("w", dir=directory, delete=False, suffix=".tmp") as f:
    f.write("\n".join(lines) + "\n")
os.replace(f.name, table_path)
print("\n".join(lines))
print(f"table: {table_path}")
if failed:
    print("failed runs: " + ", ".join(failed), file=sys.stderr)
    sys.exit(1)
EOF
