#!/usr/bin/env bash
# Times `konstrukt bench trace` and Embree 3 (the peers' trace_embree, variants single
# and packet8) side by side on the protocol's inputs (docs/BENCHMARKS.md, task
# `trace`), alternating them within each round so that all see the same load, then
# compares the last round's pictures with the peers' imgdiff. The ray tracer's figures
# in docs/PERFORMANCE.md were taken this way.
#
# usage: compare.sh PEERS_DIR OUT_DIR [ROUNDS] [FRAMES]
#   PEERS_DIR  a built copy of the peer harnesses (trace_embree, imgdiff, gen_spheres.py)
#   OUT_DIR    where inputs, images and results.jsonl go
# env: KONSTRUKT (the binary; default target/release/konstrukt), THREADS (default 2),
#      MESHES (the folder with stanford-bunny.obj and ogre.obj; default tests/data/meshes),
#      SPHERES (the spheres:N inputs; default "16 1"; "16 1 144" adds a 1,019,520-triangle
#      grid as the big model), BEFORE (an earlier konstrukt binary, run right after the
#      current one in each round, recorded as who "before")
set -euo pipefail
peers=$(cd "$1" && pwd)
out=$2
rounds=${3:-3}
frames=${4:-20}
root=$(cd "$(dirname "$0")/../../.." && pwd)
bin=${KONSTRUKT:-$root/target/release/konstrukt}
threads=${THREADS:-2}
meshes=${MESHES:-$root/tests/data/meshes}
mkdir -p "$out"
results=$out/results.jsonl
: > "$results"

inputs=()
for n in ${SPHERES:-16 1}; do
    [ -f "$out/s$n.obj" ] || python3 "$peers/gen_spheres.py" "$n" "$out/s$n.obj" "$out/s$n.json" 2>/dev/null
    inputs+=("spheres:$n $out/s$n.obj $out/s$n.json")
done
inputs+=("bunny $meshes/stanford-bunny.obj $root/assets/bench/bunny.json")
inputs+=("ogre $meshes/ogre.obj $root/assets/bench/ogre.json")

field() { grep -o "\"$1\":[0-9.]*" <<< "$2" | cut -d: -f2; }

for round in $(seq 1 "$rounds"); do
    for entry in "${inputs[@]}"; do
        read -r name obj cam <<< "$entry"
        tag=${name/:/}
        ours=$("$bin" bench trace --obj "$obj" --camera "$cam" --frames "$frames" \
            --threads "$threads" --out "$out/ours_$tag.png")
        echo "{\"input\":\"$name\",\"round\":$round,\"who\":\"konstrukt\",\"result\":$ours}" >> "$results"
        line="$name round $round: konstrukt $(field mrays_per_s "$ours") Mrays/s build $(field build_ms "$ours") ms"
        if [ -n "${BEFORE:-}" ]; then
            old=$("$BEFORE" bench trace --obj "$obj" --camera "$cam" --frames "$frames" \
                --threads "$threads" --out "$out/before_$tag.png")
            echo "{\"input\":\"$name\",\"round\":$round,\"who\":\"before\",\"result\":$old}" >> "$results"
            line="$line, before $(field mrays_per_s "$old") build $(field build_ms "$old")"
        fi
        for v in single packet8; do
            peer=$("$peers/trace_embree" --obj "$obj" --camera "$cam" --frames "$frames" \
                --threads "$threads" --variant "$v" --out "$out/embree_${v}_$tag.png" 2>/dev/null)
            echo "{\"input\":\"$name\",\"round\":$round,\"who\":\"embree_$v\",\"result\":$peer}" >> "$results"
            line="$line, embree $v $(field mrays_per_s "$peer") build $(field build_ms "$peer")"
        done
        echo "$line (load $(cut -d' ' -f1 /proc/loadavg))" >&2
    done
done

for entry in "${inputs[@]}"; do
    read -r name _ _ <<< "$entry"
    tag=${name/:/}
    diff=$("$peers/imgdiff" "$out/ours_$tag.png" "$out/embree_single_$tag.png")
    echo "{\"input\":\"$name\",\"who\":\"imgdiff\",\"result\":$diff}" >> "$results"
done
echo "wrote $results" >&2
