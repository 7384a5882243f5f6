#!/usr/bin/env bash
# slaim_viewer end to end on a few frames of the CI room, validation layer on:
#   check_viewer.sh headless VIEWER CHECKER CONFIG WORK
#     no window: zero validation messages, the ATE bound, one PNG per frame of the right size
#     whose map panel is not blank
#   check_viewer.sh window VIEWER CHECKER CONFIG WORK
#     the same in a window under Xvfb; the window's content, captured by xwd while the viewer
#     holds its last frame, is that frame's PNG. Without xvfb-run or xwd it is skipped (exit 77),
#     except in CI (CI=true), where tools/setup-debian.sh installs them and it fails instead.
set -u
mode=$1
viewer=$2
checker=$3
config=$4
work=$5
rm -rf "$work" && mkdir -p "$work"
frames=6
# 80x60 frames shown in 240-pixel-high panels: each image panel is 320 wide.
panel_width=320
panel_height=240
# Measured: the map panels score 7.0-9.3 dB against their input panels (the map of these few CI
# iterations is a grey haze: an image of the input's mean colour scores 13.9 dB), a black panel 5.0 dB.
min_psnr=6.5
args=("$config" --max-frames "$frames" --validate --max-ate-cm 3 --view-scale 0.5 --panel-height "$panel_height"
      --png-dir "$work/frames")
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

case "$mode" in
  headless)
    # Bad input: a one-line error naming what was wrong, a non-zero exit, nothing written.
    if "$viewer" "$work/missing.yaml" --headless --png-dir "$work/bad" >/dev/null 2>"$work/bad.txt" ||
       ! grep -q "missing.yaml" "$work/bad.txt" || [ -e "$work/bad" ]; then
      fail "a missing config must exit non-zero naming the file before writing anything: $(cat "$work/bad.txt")"
    fi
    if "$viewer" "$config" --headless --view-scale 2 >/dev/null 2>"$work/bad.txt" || ! grep -q "view-scale" "$work/bad.txt"; then
      fail "--view-scale 2 must be refused naming the option: $(cat "$work/bad.txt")"
    fi
    "$viewer" "${args[@]}" --headless >"$work/stdout.txt" 2>"$work/stderr.txt"
    status=$?
    ;;
  window)
    for tool in xvfb-run xwd; do
      if ! command -v "$tool" >/dev/null; then
        if [ "${CI:-}" = true ]; then
          echo "FAIL: $tool is missing (tools/setup-debian.sh installs it)"
          exit 1
        fi
        echo "SKIP: $tool is missing (Debian: tools/setup-debian.sh installs xvfb and x11-apps)"
        exit 77
      fi
    done
    # Inside the X server: the viewer in the background, the capture once it holds its last
    # frame, then the viewer's own exit status.
    xvfb-run -a -s "-screen 0 1600x1200x24" bash -c '
      work=$1; shift
      "$@" --hold 5 >"$work/stdout.txt" 2>"$work/stderr.txt" &
      pid=$!
      # As long as the viewer runs (CTest'"'"'s timeout bounds it).
      while kill -0 "$pid" 2>/dev/null && ! grep -q "holding the last frame" "$work/stderr.txt" 2>/dev/null; do
        sleep 0.2
      done
      if grep -q "holding the last frame" "$work/stderr.txt"; then
        xwd -silent -name "slaim viewer" -out "$work/window.xwd" || echo "xwd failed" >>"$work/stderr.txt"
      fi
      wait "$pid"
    ' viewer "$work" "$viewer" "${args[@]}"
    status=$?
    ;;
  *)
    echo "usage: check_viewer.sh headless|window VIEWER CHECKER CONFIG WORK" >&2
    exit 2
    ;;
esac

cat "$work/stdout.txt"
[ "$status" -eq 0 ] || { fail "slaim_viewer exited with $status:"; tail -n 30 "$work/stderr.txt"; }
# 40x30 views fit one batch of 2048 rays (ViewOptions): one batch a frame, in the viewer's command
# buffer. Views split over several batches there are tested in tests/slam/test_view_renderer.cpp.
grep -q "^$frames frames; ATE RMSE .* cm over $frames poses; $frames view batches in the application's command buffers; 0 validation messages$" "$work/stdout.txt" ||
  fail "the summary line does not report $frames frames, the ATE, $frames view batches and zero validation messages"
grep -q "^slaim_viewer: $([ "$mode" = window ] && echo "a window" || echo headless) on " "$work/stderr.txt" ||
  fail "the viewer did not run in the $mode mode"
"$checker" frames "$work/frames" "$frames" "$panel_width" "$panel_height" "$min_psnr" || fail "the PNG pictures"
[ "$(find "$work/frames" -name 'frame_*.png' | wc -l)" -eq "$frames" ] || fail "expected exactly $frames PNGs"
if [ "$mode" = window ]; then
  if [ -f "$work/window.xwd" ]; then
    "$checker" capture "$work/window.xwd" "$work/frames/frame_$(printf %04d $((frames - 1))).png" ||
      fail "the window's content"
  else
    fail "no capture of the window was taken"
  fi
fi
if [ "$failures" -ne 0 ]; then
  echo "$failures failure(s)"
  exit 1
fi
echo "slaim_viewer ($mode): all checks passed"
