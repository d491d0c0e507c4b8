#!/usr/bin/env bash
# OBJ loading beside its peers, as whole processes, alternated round by round:
#   konstrukt inspect FILE                  (load, check, attach faces, one JSON line)
#   obj_load konstrukt FILE                 (konstrukt-mesh's loader alone)
#   obj_load tobj FILE                      (tobj's own load_obj, the same mesh)
#   assimp info FILE                        (Open Asset Import Library, Debian's assimp-utils)
#   BASE inspect FILE                       (optional: another build's inspect, such as main's)
# Wall time and peak RSS from GNU time; medians over ROUNDS, and each round's ratios.
#
# usage: scripts/bench-obj.sh KONSTRUKT OBJ_LOAD FILE.obj [ROUNDS [BASE]]
#   KONSTRUKT: target/release/konstrukt
#   OBJ_LOAD:  target/release/examples/obj_load
#              (cargo build --release -p konstrukt-mesh --example obj_load)
#   BASE:      a konstrukt binary to compare inspect with, in the same rounds
set -euo pipefail
konstrukt=$1 obj_load=$2 file=$3 rounds=${4:-5} base=${5:-}
have_assimp=$(command -v assimp >/dev/null && echo 1 || echo 0)

measure() { # name, command...: prints "name seconds max_rss_kib"
    local name=$1; shift
    local log; log=$(mktemp)
    /usr/bin/time -v "$@" >/dev/null 2>"$log" || { cat "$log" >&2; rm -f "$log"; return 1; }
    awk -v n="$name" '
        /Elapsed \(wall clock\)/ { split($NF, t, ":"); s = (length(t) == 3) ? t[1]*3600 + t[2]*60 + t[3] : t[1]*60 + t[2] }
        /Maximum resident set size/ { r = $NF }
        END { printf "%s %.3f %d\n", n, s, r }' "$log"
    rm -f "$log"
}

results=$(mktemp)
for r in $(seq 1 "$rounds"); do
    {
        measure inspect "$konstrukt" inspect "$file" | sed "s/^/$r /"
        measure loader "$obj_load" konstrukt "$file" | sed "s/^/$r /"
        measure tobj "$obj_load" tobj "$file" | sed "s/^/$r /"
        if [ "$have_assimp" = 1 ]; then measure assimp assimp info "$file" | sed "s/^/$r /"; fi
        if [ -n "$base" ]; then measure base "$base" inspect "$file" | sed "s/^/$r /"; fi
    } >> "$results"
done

echo "file: $file, rounds: $rounds, load average: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "median (s, MiB):"
for n in inspect loader tobj assimp base; do
    awk -v n="$n" '$2 == n { print $3, $4 }' "$results" | sort -n |
        awk -v n="$n" '{ t[NR] = $1; m[NR] = $2 } END { if (NR) printf "  %-8s %7.3f s %7.1f MiB\n", n, t[int((NR+1)/2)], m[int((NR+1)/2)] / 1024 }'
done
echo "per round: inspect/tobj, inspect/assimp, loader/tobj, inspect/base, base/assimp"
awk '{ v[$1 " " $2] = $3 } END {
    for (r = 1; ("" r " inspect") in v; r++) {
        a = (r " assimp") in v ? sprintf("%.3f", v[r " inspect"] / v[r " assimp"]) : "-"
        b = (r " base") in v ? sprintf("%.3f", v[r " inspect"] / v[r " base"]) : "-"
        ba = (r " base") in v && (r " assimp") in v ? sprintf("%.3f", v[r " base"] / v[r " assimp"]) : "-"
        printf "  round %d: %.3f, %s, %.3f, %s, %s\n", r, v[r " inspect"] / v[r " tobj"], a, v[r " loader"] / v[r " tobj"], b, ba
    } }' "$results"
rm -f "$results"
