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
# The view's size and the part count, read once before the camera moves: nothing but
# the editor and Xvfb runs while it does (a Python started ten times a second to poll
# the layout file took a tenth of this machine's two cores from the frames it timed).
read -r vw vh parts <<<"$(python3 -c "import json; l=json.load(open('$work/layout.json')); print(l['view'][2], l['view'][3], l['parts'])")"
xdotool keydown "$key"
sleep 1
n0=$(wc -l <"$work/timings.jsonl")
sleep "$secs"
n1=$(wc -l <"$work/timings.jsonl")
xdotool keyup "$key"
sed -n "$((n0 + 1)),${n1}p" "$work/timings.jsonl" >"$work/moving.jsonl"
python3 - "$work/moving.jsonl" "$vw" "$vh" "$parts" "${MOVE:-w}" <<'PY'
import json, statistics, sys
timings, vw, vh, parts, move = sys.argv[1:6]
# The frames drawn while the key was held (one line each): frames a second of wall
# time between the first and the last, the median frame, and the stages' medians (none
# from a build that does not write them).
rows = [json.loads(l) for l in open(timings)]
if len(rows) < 2:
    sys.exit(f"editor-fps.sh: only {len(rows)} frames drawn while the key was held")
fps = (len(rows) - 1) / ((rows[-1]['t_ms'] - rows[0]['t_ms']) / 1000)
ms = statistics.median(r['frame_ms'] for r in rows)
staged = [r for r in rows if 'stages_ms' in r]
stages = {k: round(statistics.median(r['stages_ms'][k] for r in staged), 2) for k in staged[0]['stages_ms']} if staged else {}
print(f'{{"window":"1280x720","view":"{vw}x{vh}","parts":{parts},"move":"{move}","fps":{fps:.1f},"median_frame_ms":{ms:.2f},"stages_ms":{json.dumps(stages)}}}')
PY
