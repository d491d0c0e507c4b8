#!/usr/bin/env bash
# Times opening and rendering real LDraw models, whole process from start to a written
# 1280×720 PNG, with peak memory: LeoCAD 21.06 (the reference program) and, when given,
# `konstrukt render MODEL --mode raster --ldraw ZIP`, run alternately so that both
# see the same machine load. Prints the median wall time and the largest peak RSS of
# each over RUNS runs (after one untimed warm-up run each), and konstrukt's ratios to
# LeoCAD, plus the machine's load (`uptime`) before and after.
#
# usage: scripts/bench-ldraw.sh [--runs N] [--cold] [--zip complete.zip] [--konstrukt BIN] [MODEL...]
#
#   --runs N        timed runs per program and model (default 5)
#   --cold          empty LeoCAD's disk cache before each of its runs (see below)
#   --zip FILE      the LDraw library both programs read (default
#                   ../shared/data/ldraw/complete.zip beside the repository, or $LDRAW_ZIP)
#   --konstrukt BIN also time this konstrukt binary (e.g. target/release/konstrukt)
#   MODEL...        .mpd/.ldr files (default: the Space Shuttle and the Kings Castle
#                   from tests/data/ldraw/)
#
# Needs: leocad, Xvfb (package xvfb), GNU time at /usr/bin/time (package time).
# LeoCAD runs on a private Xvfb display with a scratch HOME, so its settings and its
# disk cache do not touch the user's. LeoCAD 21.06 caches the library's index and
# every part mesh it has loaded under ~/.cache (built in the warm-up run), so by default
# its runs are warm: they reuse those meshes; --cold times a first open instead.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
runs=5
cold=false
zip=${LDRAW_ZIP:-$root/../shared/data/ldraw/complete.zip}
konstrukt=
models=()
usage() { sed -n '9,17p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2; exit 2; }
while (($#)); do
    case $1 in
        --runs) runs=${2:-}; shift 2 || usage ;;
        --cold) cold=true; shift ;;
        --zip) zip=${2:-}; shift 2 || usage ;;
        --konstrukt) konstrukt=${2:-}; shift 2 || usage ;;
        -h | --help) usage ;;
        -*) echo "bench-ldraw: unknown option $1" >&2; usage ;;
        *) models+=("$1"); shift ;;
    esac
done
if ! [[ $runs =~ ^[0-9]+$ ]] || ((runs == 0)); then
    echo "bench-ldraw: --runs needs a whole number above 0, not '$runs'" >&2
    exit 2
fi
if ((${#models[@]} == 0)); then
    models=("$root/tests/data/ldraw/1682-1 - Space Shuttle.mpd" "$root/tests/data/ldraw/6080 - Kings Castle.mpd")
fi
for tool in leocad Xvfb /usr/bin/time; do
    if ! command -v "$tool" >/dev/null; then
        echo "bench-ldraw: $tool not found (apt-get install leocad xvfb time)" >&2
        exit 1
    fi
done
[[ -f $zip ]] || { echo "bench-ldraw: $zip: no such library zip (give --zip)" >&2; exit 1; }
zip=$(realpath "$zip")
for model in "${models[@]}"; do
    [[ -f $model ]] || { echo "bench-ldraw: $model: no such model" >&2; exit 1; }
done
if [[ -n $konstrukt ]]; then
    [[ -x $konstrukt ]] || { echo "bench-ldraw: $konstrukt: not an executable" >&2; exit 1; }
    konstrukt=$(realpath "$konstrukt")
fi

work=$(mktemp -d)
mkdir -p "$work/home" "$work/run"
chmod 700 "$work/run"
xvfb=
cleanup() {
    if [[ -n $xvfb ]]; then kill "$xvfb" 2>/dev/null || true; fi
    rm -rf "$work"
}
trap cleanup EXIT
# A free display number: the first without an X lock file.
display=99
while [[ -e /tmp/.X$display-lock ]]; do display=$((display + 1)); done
Xvfb ":$display" -screen 0 1920x1080x24 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
for _ in $(seq 50); do [[ -e /tmp/.X11-unix/X$display ]] && break; sleep 0.1; done
export DISPLAY=":$display" HOME="$work/home" XDG_RUNTIME_DIR="$work/run"

# Runs one program under GNU time; appends "seconds kilobytes" to the file $1.
# Fails, with $reason set to its exit status and error message, when it exits non-zero
# or writes no picture.
reason=
timed() {
    local record=$1 picture=$2 name=$3
    shift 3
    rm -f "$picture"
    local status=0
    /usr/bin/time -f '%e %M' -o "$work/time" "$@" >"$work/log" 2>&1 || status=$?
    if ((status != 0)) || [[ ! -s $picture ]]; then
        local said
        # The first line that says "error", else the last line it wrote.
        said=$(grep -m1 -i 'error' "$work/log" || grep -v '^[[:space:]]*$' "$work/log" | tail -1 || true)
        if ((status != 0)); then
            reason="exit status $status${said:+: $said}"
        else
            reason="no picture written${said:+: $said}"
        fi
        echo "bench-ldraw: $name failed on ${model##*/}: $reason" >&2
        return 1
    fi
    tail -1 "$work/time" >>"$record"
}
leocad_run() {
    if $cold; then rm -rf "$HOME/.cache"; fi
    timed "$1" "$work/leocad.png" LeoCAD \
        leocad -l "$zip" -i "$work/leocad.png" -w 1280 -h 720 "$model"
}
konstrukt_run() {
    timed "$1" "$work/konstrukt.png" konstrukt \
        "$konstrukt" render "$model" --mode raster --ldraw "$zip" \
        -o "$work/konstrukt.png" --width 1280 --height 720
}
median() { sort -n | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
largest() { sort -n | tail -1; }

# konstrukt must open a model before anything is timed: until it reads LDraw, say so.
if [[ -n $konstrukt ]]; then
    model=${models[0]}
    if ! konstrukt_run /dev/null 2>/dev/null; then
        echo "bench-ldraw: $konstrukt cannot render ${model##*/} with --ldraw yet ($reason)" >&2
        exit 1
    fi
fi

echo "machine: $(nproc) cores; load before: $(uptime | sed 's/.*load average: //')"
echo "library: ${zip##*/}; $runs timed runs each after one warm-up; 1280x720 PNG;" \
    "LeoCAD cache: $($cold && echo "emptied before each run" || echo warm)"
rows=()
for model in "${models[@]}"; do
    name=${model##*/}
    : >"$work/leocad.times"
    : >"$work/konstrukt.times"
    leocad_run /dev/null
    if [[ -n $konstrukt ]]; then konstrukt_run /dev/null; fi
    for _ in $(seq "$runs"); do
        leocad_run "$work/leocad.times"
        if [[ -n $konstrukt ]]; then konstrukt_run "$work/konstrukt.times"; fi
    done
    l_wall=$(cut -d' ' -f1 "$work/leocad.times" | median)
    l_rss=$(cut -d' ' -f2 "$work/leocad.times" | largest)
    row=$(printf '%-44s %9.2f %9.0f' "$name" "$l_wall" "$((l_rss / 1024))")
    if [[ -n $konstrukt ]]; then
        k_wall=$(cut -d' ' -f1 "$work/konstrukt.times" | median)
        k_rss=$(cut -d' ' -f2 "$work/konstrukt.times" | largest)
        ratios=$(awk -v kw="$k_wall" -v lw="$l_wall" -v kr="$k_rss" -v lr="$l_rss" \
            'BEGIN { printf "%7.2f %7.2f", (lw > 0 ? kw / lw : 0), kr / lr }')
        row+=$(printf ' %9.2f %9.0f %s' "$k_wall" "$((k_rss / 1024))" "$ratios")
    fi
    rows+=("$row")
done

echo
if [[ -n $konstrukt ]]; then
    printf '%-44s %9s %9s %9s %9s %7s %7s\n' model "LeoCAD s" "LeoCAD MB" "konst. s" "konst. MB" "time x" "mem x"
else
    printf '%-44s %9s %9s\n' model "LeoCAD s" "LeoCAD MB"
fi
printf '%s\n' "${rows[@]}"
echo
echo "median wall seconds, largest peak RSS (MiB); x = konstrukt / LeoCAD"
echo "load after: $(uptime | sed 's/.*load average: //')"
