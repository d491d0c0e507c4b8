#!/usr/bin/env bash
# Times the BVH build alone against Embree 3's: per round and input, `konstrukt bench
# trace --frames 1` (its build_ms is the median of 5 builds, docs/BENCHMARKS.md), then
# the BEFORE binary if given, then the peers' trace_embree (variant single, also the
# median of 5 builds of a new scene each), alternated so that all see the same load.
# One build figure per round, as compare.sh gives, scatters widely on a loaded
# machine; this takes many rounds of the builds only, each a few seconds.
#
# usage: build_compare.sh PEERS_DIR OUT_DIR [ROUNDS]
#   PEERS_DIR  a built copy of the peer harnesses (trace_embree, gen_spheres.py)
#   OUT_DIR    where inputs and builds.jsonl go
# env: KONSTRUKT, BEFORE, THREADS, MESHES, SPHERES as for compare.sh
set -euo pipefail
peers=$(cd "$1" && pwd)
out=$2
rounds=${3:-7}
root=$(cd "$(dirname "$0")/../../.." && pwd)
bin=${KONSTRUKT:-$root/target/release/konstrukt}
threads=${THREADS:-2}
meshes=${MESHES:-$root/tests/data/meshes}
mkdir -p "$out"
results=$out/builds.jsonl
: > "$results"

inputs=()
for n in ${SPHERES:-16 1}; do
    [ -f "$out/s$n.obj" ] || python3 "$peers/gen_spheres.py" "$n" "$out/s$n.obj" "$out/s$n.json" 2>/dev/null
    inputs+=("spheres:$n $out/s$n.obj $out/s$n.json")
done
inputs+=("bunny $meshes/stanford-bunny.obj $root/assets/bench/bunny.json")
inputs+=("ogre $meshes/ogre.obj $root/assets/bench/ogre.json")

build() { grep -o '"build_ms":[0-9.]*' <<< "$1" | cut -d: -f2; }

for round in $(seq 1 "$rounds"); do
    for entry in "${inputs[@]}"; do
        read -r name obj cam <<< "$entry"
        ours=$(build "$("$bin" bench trace --obj "$obj" --camera "$cam" --frames 1 --threads "$threads")")
        old=null
        if [ -n "${BEFORE:-}" ]; then
            old=$(build "$("$BEFORE" bench trace --obj "$obj" --camera "$cam" --frames 1 --threads "$threads")")
        fi
        peer=$(build "$("$peers/trace_embree" --obj "$obj" --camera "$cam" --frames 1 \
            --threads "$threads" --variant single 2>/dev/null)")
        echo "{\"input\":\"$name\",\"round\":$round,\"konstrukt\":$ours,\"before\":$old,\"embree\":$peer,\"load\":$(cut -d' ' -f1 /proc/loadavg)}" >> "$results"
        echo "$name round $round: build konstrukt $ours ms, before $old, embree $peer ($(awk "BEGIN{printf \"%.2f\", $ours/$peer}") of embree; load $(cut -d' ' -f1 /proc/loadavg))" >&2
    done
done
echo "wrote $results" >&2
