#!/usr/bin/env bash
# Measures the editor's design-mode frame rate while the camera moves, under Xvfb at
# 1280×720: frames drawn per second of wall time, the median time to draw one frame
# (egui panels + rasterizer + copy into the window), and the median of each of the
# frame's stages (`KONSTRUKT_TIMINGS`: egui's layout, the buffer, the view, the copy,
# egui's drawing, the present, the title and layout file after it).
#
# usage: scripts/editor-fps.sh [path/to/konstrukt] [seconds] [konstrukt's arguments...]
#   The arguments open the model (default: --demo, the castle of standard parts), e.g.
#   `scripts/editor-fps.sh target/release/konstrukt 5 model.ldr --ldraw LIBRARY`.
# env: MOVE=w (default: W held, the camera flies forward) or MOVE=orbit (E held, the
#      camera orbits the model's centre).
set -euo pipefail
bin=$(realpath "${1:-target/release/konstrukt}")
secs=${2:-5}
shift $(($# < 2 ? $# : 2))
[ $# -gt 0 ] || set -- --demo
case "${MOVE:-w}" in
  w) key=w ;;
  orbit) key=e ;;
  *) echo "editor-fps.sh: MOVE must be w or orbit, not ${MOVE}" >&2; exit 2 ;;
esac
work=$(mktemp -d)
display=":${KONSTRUKT_TEST_DISPLAY:-96}"
Xvfb "$display" -screen 0 1280x720x24 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
# Waited for, so that a run started right after this one finds the display free.
trap 'kill $app $xvfb 2>/dev/null || true; wait 2>/dev/null || true' EXIT
export DISPLAY="$display" KONSTRUKT_UI_LAYOUT="$work/layout.json" KONSTRUKT_RECOVERY="$work/rec.json" \
    KONSTRUKT_TIMINGS="$work/timings.jsonl"
for _ in $(seq 200); do xdotool getdisplaygeometry >/dev/null 2>&1 && break; sleep 0.1; done
"$bin" "$@" >/dev/null 2>&1 &
app=$!
wid=$(xdotool search --sync --name "konstrukt" | head -1)
xdotool windowmove "$wid" 0 0
xdotool windowfocus --sync "$wid"
# A big model takes a while to open: wait until its parts are in the layout file.
for _ in $(seq 600); do
  [ -s "$work/layout.json" ] && python3 -c "import json,sys; sys.exit(json.load(open('$work/layout.json'))['parts'] == 0)" 2>/dev/null && break
  sleep 0.1
done
sleep 2
read_layout() { python3 -c "import json; l=json.load(open('$work/layout.json')); print(l['frames'], l['frame_ms'], l['view'][2], l['view'][3], l['parts'])"; }
xdotool keydown "$key"
sleep 1
read -r f0 _ vw vh parts <<<"$(read_layout)"
t0=$(date +%s.%N)
n0=$(wc -l <"$work/timings.jsonl")
samples=()
for _ in $(seq $((secs * 10))); do
    sleep 0.1
    read -r _ ms _ _ _ <<<"$(read_layout)"
    samples+=("$ms")
done
read -r f1 _ _ _ _ <<<"$(read_layout)"
t1=$(date +%s.%N)
n1=$(wc -l <"$work/timings.jsonl")
xdotool keyup "$key"
sed -n "$((n0 + 1)),${n1}p" "$work/timings.jsonl" >"$work/moving.jsonl"
python3 - "$work/moving.jsonl" "$f0" "$f1" "$t0" "$t1" "$vw" "$vh" "$parts" "${MOVE:-w}" "${samples[@]}" <<'PY'
import json, statistics, sys
timings = sys.argv[1]
f0, f1, t0, t1, vw, vh, parts, move = int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5]), sys.argv[6], sys.argv[7], sys.argv[8], sys.argv[9]
ms = [float(x) for x in sys.argv[10:]]
# The frames drawn while the key was held: their stages' medians (none from a build
# that does not write them).
rows = [r for r in map(json.loads, open(timings)) if 'stages_ms' in r]
stages = {k: round(statistics.median(r['stages_ms'][k] for r in rows), 2) for k in rows[0]['stages_ms']} if rows else {}
print(f'{{"window":"1280x720","view":"{vw}x{vh}","parts":{parts},"move":"{move}","fps":{(f1 - f0) / (t1 - t0):.1f},"median_frame_ms":{statistics.median(ms):.2f},"stages_ms":{json.dumps(stages)}}}')
PY
