#!/usr/bin/env bash
# End-to-end test of the editor window under a real X server (Xvfb), driven with
# xdotool as a person would: add a cube, add a second one and click one of its
# phantoms, toggle Render, orbit with E, undo and redo, save with Ctrl+S, quit with Ctrl+Q.
# It asserts on the saved scene file and on the screenshots' pixels.
#
# usage: tests/e2e/window.sh path/to/konstrukt [output-folder-for-screenshots]
# Needs Debian's xvfb, xdotool, x11-apps (xwd) and imagemagick (convert), and python3.
set -euo pipefail

bin=$(realpath "$1")
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${2:-$(mktemp -d)}
mkdir -p "$out"
out=$(realpath "$out")
work=$(mktemp -d)
display=":${KONSTRUKT_TEST_DISPLAY:-97}"
passed=0
failed=0

Xvfb "$display" -screen 0 1600x1000x24 -nolisten tcp >"$work/xvfb.log" 2>&1 &
xvfb=$!
app=""
cleanup() {
    [ -n "$app" ] && kill "$app" 2>/dev/null || true
    kill "$xvfb" 2>/dev/null || true
}
trap cleanup EXIT
export DISPLAY="$display"
for _ in $(seq 50); do xdotool getdisplaygeometry >/dev/null 2>&1 && break; sleep 0.1; done

export KONSTRUKT_UI_LAYOUT="$work/layout.json"
export KONSTRUKT_RECOVERY="$work/recovery.json"
cd "$work"
"$bin" >"$work/app.log" 2>&1 &
app=$!

ok() { passed=$((passed + 1)); echo "ok - $1"; }
fail() { failed=$((failed + 1)); echo "FAILED - $1"; }
check() { if eval "$2"; then ok "$1"; else fail "$1"; fi; }

# layout KEY: a value from the window's layout file (python expression on `l`).
layout() { python3 -c "import json,sys; l=json.load(open('$work/layout.json')); print($1)" 2>/dev/null; }
# wait_for EXPR [SECONDS]: until the layout expression prints True.
wait_for() {
    local t=${2:-20}
    for _ in $(seq $((t * 10))); do
        [ "$(layout "$1")" = "True" ] && return 0
        sleep 0.1
    done
    echo "timed out waiting for: $1" >&2
    return 1
}
centre() { layout "' '.join(str((a+b)//2) for a,b in zip(l['widgets']['$1'][:2], l['widgets']['$1'][2:]))"; }
click_widget() {
    # shellcheck disable=SC2046
    xdotool mousemove --sync $(centre "$1") click 1
    sleep 0.3
}
shot() { xwd -root -silent | convert xwd:- "png:$out/$1.png"; }
# red COUNT-OF-PNG: pixels of the view that are the new part's red.
view_pixels() {
    python3 - "$out/$1.png" "$(layout "' '.join(map(str, l['view']))")" "$2" <<'PY'
import subprocess, sys
png, view, what = sys.argv[1], list(map(int, sys.argv[2].split())), sys.argv[3]
x, y, w, h = view
data = subprocess.run(["convert", png, "-crop", f"{w}x{h}+{x}+{y}", "+repage", "-depth", "8", "rgb:-"],
                      check=True, capture_output=True).stdout
assert len(data) == w * h * 3, (len(data), w, h)
px = [data[i:i + 3] for i in range(0, w * h * 3, 3)]
if what == "red":
    print(sum(1 for r, g, b in px if r > 90 and r > 2 * g and r > 2 * b))
else:
    open(what, "wb").write(bytes(b for p in px for b in p))
    print(len(px))
PY
}

wid=$(xdotool search --sync --name "konstrukt" | head -1)
xdotool windowmove "$wid" 0 0
xdotool windowfocus --sync "$wid"
check "the window opens and lays out its panels" 'wait_for "\"add\" in l[\"widgets\"] and l[\"view\"][2] > 0"'
check "the title names the scene" '[[ "$(xdotool getwindowname "$wid")" == "konstrukt — Untitled"* ]]'
shot 0-empty

click_widget add
check "the first cube goes straight to the origin" 'wait_for "l[\"parts\"] == 1"'
sleep 0.5
shot 1-one-cube
red1=$(view_pixels 1-one-cube red)
check "the cube is drawn in its colour ($red1 red pixels)" '[ "$red1" -gt 500 ]'

click_widget add
check "phantoms appear for the second cube" 'wait_for "len(l[\"phantoms\"]) > 0 and any(l[\"phantoms\"])"'
target=$(layout "' '.join(map(str, next(p for p in l['phantoms'] if p)))")
# shellcheck disable=SC2086
xdotool mousemove --sync $target
sleep 0.5
shot 2-phantoms
# shellcheck disable=SC2086
xdotool mousemove --sync $target click 1
check "clicking a phantom places the second cube" 'wait_for "l[\"parts\"] == 2 and not l[\"phantoms\"]"'
sleep 0.5
shot 3-two-cubes
red3=$(view_pixels 3-two-cubes red)
check "two cubes show more red than one ($red3 > $red1)" '[ "$red3" -gt $((red1 * 3 / 2)) ]'

click_widget render
check "Render traces the view to the end" 'wait_for "l[\"render\"] and l[\"trace_finished\"]" 60'
sleep 0.5
shot 4-render
# changed_pixels A B: view pixels that differ by more than 24 in a channel between two
# screenshots.
changed_pixels() {
    view_pixels "$1" "$work/$1.rgb" >/dev/null
    view_pixels "$2" "$work/$2.rgb" >/dev/null
    python3 -c "
a=open('$work/$1.rgb','rb').read(); b=open('$work/$2.rgb','rb').read()
print(sum(1 for i in range(0, min(len(a),len(b)), 3) if max(abs(a[i+k]-b[i+k]) for k in range(3)) > 24))"
}
changed=$(changed_pixels 3-two-cubes 4-render)
red4=$(view_pixels 4-render red)
check "the render shows the cubes ($red4 red pixels)" '[ "$red4" -gt "$red1" ]'
check "the render differs from the design view ($changed pixels)" '[ "$changed" -gt 300 ]'
click_widget render
check "Render off returns to the design view" 'wait_for "not l[\"render\"]"'

# Holding E orbits the camera about the model's centre: the view changes, and the
# cubes stay in it.
xdotool windowfocus --sync "$wid"
xdotool mousemove --sync "$(layout "l['view'][0] + 20")" "$(layout "l['view'][1] + 20")"
sleep 0.3
shot 5-before-orbit
xdotool keydown e
sleep 0.8
xdotool keyup e
sleep 0.5
shot 6-orbited
orbited=$(changed_pixels 5-before-orbit 6-orbited)
red6=$(view_pixels 6-orbited red)
check "holding E orbits the view ($orbited pixels changed)" '[ "$orbited" -gt 300 ]'
check "the orbited view still shows the cubes ($red6 red pixels)" '[ "$red6" -gt "$red1" ]'

xdotool windowfocus --sync "$wid"
xdotool mousemove --sync "$(layout "l['view'][0] + 20")" "$(layout "l['view'][1] + 20")"
xdotool key --clearmodifiers ctrl+z
check "Ctrl+Z undoes the placement" 'wait_for "l[\"parts\"] == 1"'
xdotool key --clearmodifiers ctrl+y
check "Ctrl+Y redoes it" 'wait_for "l[\"parts\"] == 2"'
xdotool key --clearmodifiers ctrl+z
wait_for 'l["parts"] == 1' || true
xdotool key --clearmodifiers ctrl+shift+z
check "Ctrl+Shift+Z redoes too" 'wait_for "l[\"parts\"] == 2"'

xdotool key --clearmodifiers ctrl+s
sleep 0.5
xdotool key --clearmodifiers Return
check "Ctrl+S saves the scene" 'for _ in $(seq 50); do [ -f "$work/scene.json" ] && break; sleep 0.1; done; [ -f "$work/scene.json" ]'
check "the saved scene has two attached cubes" 'python3 -c "
import json; s = json.load(open(\"$work/scene.json\"))
parts = s[\"parts\"]; ids = {p[\"id\"] for p in parts}
assert len(parts) == 2, parts
assert all(p[\"source\"] == {\"standard\": \"cube\"} for p in parts), parts
c = s[\"connections\"]
assert len(c) == 1 and {c[0][\"parent\"], c[0][\"child\"]} == ids, c
"'
# The window's render is the headless ray tracer's picture of the saved scene.
read -r vw vh <<<"$(layout "' '.join(map(str, l['view'][2:]))")"
"$bin" render "$work/scene.json" --mode trace --width "$vw" --height "$vh" -o "$work/headless.png" 2>/dev/null || true
same=$(python3 - "$work/headless.png" "$work/4-render.rgb" "$vw" "$vh" <<'PY'
import subprocess, sys
png, rgb, w, h = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
try:
    a = subprocess.run(["convert", png, "-depth", "8", "rgb:-"], check=True, capture_output=True).stdout
except Exception:
    print("0 1"); sys.exit()
b = open(rgb, "rb").read()
fg = [i for i in range(0, w * h * 3, 3) if a[i] or a[i + 1] or a[i + 2]]
close = sum(1 for i in fg if max(abs(a[i + k] - b[i + k]) for k in range(3)) <= 8)
print(close, len(fg))
PY
)
read -r close fg <<<"$same"
check "the window's render matches \`konstrukt render\` of the saved scene ($close of $fg model pixels)" '[ "$fg" -gt 1000 ] && [ $((close * 100)) -ge $((fg * 98)) ]'
check "the title follows the saved file" 'wait_for "not l[\"dirty\"]" && [[ "$(xdotool getwindowname "$wid")" == "konstrukt — scene" ]]'

xdotool key --clearmodifiers ctrl+q
code=0
for _ in $(seq 50); do kill -0 "$app" 2>/dev/null || break; sleep 0.1; done
if kill -0 "$app" 2>/dev/null; then code=99; else wait "$app" || code=$?; fi
app=""
check "Ctrl+Q quits a saved scene at once, exit code 0 (got $code)" '[ "$code" -eq 0 ]'
check "a clean quit leaves no recovery file" '[ ! -e "$work/recovery.json" ]'
check "nothing panicked" '! grep -q panicked "$work/app.log"'

# The recovery file: unsaved work survives a kill.
start_app() {
    rm -f "$work/layout.json"
    "$bin" "$@" >>"$work/app.log" 2>&1 &
    app=$!
    wid=$(xdotool search --sync --name "konstrukt" | head -1)
    xdotool windowmove "$wid" 0 0
    xdotool windowfocus --sync "$wid"
}
quit_app() {
    xdotool key --clearmodifiers ctrl+q
    for _ in $(seq 50); do kill -0 "$app" 2>/dev/null || break; sleep 0.1; done
    kill -0 "$app" 2>/dev/null && kill "$app"
    app=""
}
kill_app() {
    kill -9 "$app"
    wait "$app" 2>/dev/null || true
    app=""
}
add_cube() { # add_cube N: adds a cube through a phantom to a scene of N-1 parts
    click_widget add
    if [ "$1" -gt 1 ]; then
        wait_for 'len(l["phantoms"]) > 0 and any(l["phantoms"])' || true
        # shellcheck disable=SC2046
        xdotool mousemove --sync $(layout "' '.join(map(str, next(p for p in l['phantoms'] if p)))") click 1
    fi
    wait_for "l[\"parts\"] == $1 and l[\"dirty\"]"
}
recovery_parts() { python3 -c "import json; print(len(json.load(open('$work/recovery.json'))['parts']))" 2>/dev/null; }
wait_recovery() { for _ in $(seq 50); do [ "$(recovery_parts)" = "$1" ] && return 0; sleep 0.1; done; return 1; }

start_app "$work/scene.json"
check "the saved scene opens with its two cubes" 'wait_for "\"add\" in l[\"widgets\"] and l[\"parts\"] == 2 and not l[\"dirty\"]"'
check "a third cube is placed, unsaved" 'add_cube 3'
check "the unsaved work reaches the recovery file within seconds" 'wait_recovery 3'
kill_app
check "a kill leaves the recovery file" '[ "$(recovery_parts)" = 3 ]'
start_app
check "the next start offers to recover" 'wait_for "\"recover\" in l[\"widgets\"]"'
shot 5-recover-offer
quit_app
check "quitting without answering the offer keeps the recovery file" '[ "$(recovery_parts)" = 3 ]'
start_app
check "the offer stands at the start after" 'wait_for "\"recover\" in l[\"widgets\"]"'
click_widget recover
check "Recover brings back the three cubes, unsaved" 'wait_for "l[\"parts\"] == 3 and l[\"dirty\"] and \"recover\" not in l[\"widgets\"]"'
shot 6-recovered
xdotool key --clearmodifiers ctrl+s
check "Ctrl+S saves the recovered work back to the file it came from, without asking" 'for _ in $(seq 30); do python3 -c "import json,sys; sys.exit(len(json.load(open(\"$work/scene.json\"))[\"parts\"]) != 3)" && break; sleep 0.1; done; wait_for "not l[\"dirty\"]" 5'
check "the save removes the recovery file" '[ ! -e "$work/recovery.json" ]'
quit_app
start_app
check "a new start after a clean quit offers nothing" 'wait_for "\"add\" in l[\"widgets\"] and l[\"parts\"] == 0" && [ "$(layout "\"recover\" in l[\"widgets\"]")" = False ]'
add_cube 1 || true
wait_recovery 1 || true
kill_app
start_app
check "a recovery file is offered until it is answered" 'wait_for "\"discard\" in l[\"widgets\"]"'
click_widget discard
check "Discard removes it and keeps the empty scene" 'wait_for "\"discard\" not in l[\"widgets\"] and l[\"parts\"] == 0" && [ ! -e "$work/recovery.json" ]'
quit_app

# An LDraw model: it opens with its parts, a library brick is placed on it through a
# phantom, and Ctrl+S writes the model back as LDraw, every original line kept.
racer_src="$here/../data/ldraw/4016-1 - Racer.ldr"
cp "$racer_src" "$work/racer.ldr"
start_app "$work/racer.ldr"
check "an LDraw model opens with its 19 parts" 'wait_for "\"load_path\" in l[\"widgets\"] and l[\"parts\"] == 19 and not l[\"dirty\"]" 30'
check "the title names the model" '[[ "$(xdotool getwindowname "$wid")" == "konstrukt — racer"* ]]'
shot 7-ldraw-racer
click_widget load_path
xdotool type --delay 20 "3001.dat"
click_widget load
check "a library brick by name shows phantoms" 'wait_for "len(l[\"phantoms\"]) > 0 and any(l[\"phantoms\"])" 30'
# shellcheck disable=SC2046
xdotool mousemove --sync $(layout "' '.join(map(str, next(p for p in l['phantoms'] if p)))") click 1
check "clicking a phantom places the brick" 'wait_for "l[\"parts\"] == 20 and l[\"dirty\"]"'
shot 8-ldraw-brick
xdotool key --clearmodifiers ctrl+s
check "Ctrl+S writes the model back as LDraw with the brick" 'wait_for "not l[\"dirty\"]" 10 && [ "$(grep -c "^1 " "$work/racer.ldr")" -eq 20 ] && grep -q "3001.dat" "$work/racer.ldr"'
check "every line of the original model is kept" 'grep "^1 " "$racer_src" | tr -d "\r" | while IFS= read -r line; do grep -qF "$line" "$work/racer.ldr" || exit 1; done'

# Building steps on the racer (it has none of its own): automatic steps, Page Down /
# Page Up, the view of a step against all steps, the instruction book.
click_widget auto_steps
check "Automatic steps give the racer steps and show the first" 'wait_for "l[\"steps\"] > 2 and l[\"step\"] == 1 and l[\"dirty\"]"'
xdotool mousemove --sync "$(layout "l['view'][0] + 20")" "$(layout "l['view'][1] + 20")"
xdotool key --clearmodifiers Page_Down
check "Page Down shows step 2" 'wait_for "l[\"step\"] == 2"'
xdotool key --clearmodifiers Page_Up
check "Page Up shows step 1 again" 'wait_for "l[\"step\"] == 1"'
sleep 0.3
shot 11-step-1
for _ in $(seq "$(layout "l['steps']")"); do xdotool key --clearmodifiers Page_Down; done
check "Page Down after the last step shows all steps" 'wait_for "l[\"step\"] is None"'
sleep 0.3
shot 12-all-steps
changed=$(changed_pixels 11-step-1 12-all-steps)
check "step 1 and all steps look different ($changed pixels)" '[ "$changed" -gt 1000 ]'
click_widget book
xdotool key --clearmodifiers Return
check "the instruction book shows its progress in pages" 'wait_for "l[\"book\"] is not None and l[\"book\"][1] > 2" 10'
check "the book is written, the window responsive meanwhile" 'wait_for "l[\"book\"] is None and \"written\" in (l[\"message\"] or \"\")" 120'
pages=$(pdfinfo "$work/book.pdf" 2>/dev/null | awk '/^Pages:/ {print $2}')
check "the book is a PDF of ${pages:-no} pages" '[ "${pages:-0}" -ge 2 ]'
xdotool key --clearmodifiers ctrl+s
check "Ctrl+S writes the steps into the model" 'wait_for "not l[\"dirty\"]" 10 && [ "$(grep -c "^0 STEP" "$work/racer.ldr")" -ge 2 ]'
quit_app

# The parts browser on the bricks demo: search for a brick, click it, place it through
# a phantom, save, and the saved scene has the brick as an LDraw part.
rm -f "$work/scene.json"
start_app --demo bricks
check "the bricks demo opens with its 47 parts" 'wait_for "\"browser\" in l[\"widgets\"] and l[\"parts\"] == 47" 30'
click_widget browser
check "the parts browser opens with its search field" 'wait_for "\"browser_search\" in l[\"widgets\"]"'
click_widget browser_search
xdotool type --delay 20 "brick 2 x 4"
check "typing shows matches" 'wait_for "\"browser_first\" in l[\"widgets\"]" 30'
shot 9-browser
click_widget browser_first
check "a click on the first match shows its phantoms" 'wait_for "len(l[\"phantoms\"]) > 0 and any(l[\"phantoms\"])" 30'
# shellcheck disable=SC2046
xdotool mousemove --sync $(layout "' '.join(map(str, next(p for p in l['phantoms'] if p)))") click 1
check "clicking a phantom places the brick on the demo" 'wait_for "l[\"parts\"] == 48 and l[\"dirty\"]"'
shot 10-browser-brick
xdotool key --clearmodifiers ctrl+s
sleep 0.5
xdotool key --clearmodifiers Return
check "the saved scene has the brick from the browser as LDraw part 3001.dat" 'for _ in $(seq 50); do [ -f "$work/scene.json" ] && break; sleep 0.1; done; python3 -c "
import json; s = json.load(open(\"$work/scene.json\"))
names = [p[\"source\"].get(\"ldraw\", {}).get(\"name\") for p in s[\"parts\"]]
assert len(names) == 48 and names[-1] == \"3001.dat\", names[-3:]
"'
quit_app
check "nothing panicked after the kills" '! grep -q panicked "$work/app.log"'

echo "screenshots in $out"
echo "window: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
