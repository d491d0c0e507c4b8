#!/usr/bin/env bash
# Rounds of the design view's benchmark against llvmpipe, side by side (issue 16):
# per round and model, `konstrukt bench raster --scene` with culling on (and the studs'
# level of detail, tubes and inner faces skipped), with --keep-inner (the studs' level of
# detail alone), with --no-lod, with --no-cull, and the llvmpipe peer on the model
# flattened to OBJ, from the same view.
#
#   scripts/bench-design-view.sh KONSTRUKT LDRAW_DIR RASTER_OSMESA OUT_DIR MODEL...
#
# env: ROUNDS (3), FRAMES (10), BEFORE (another konstrukt binary, say the last commit's
# build: its culling-on run goes into each round too, as "before"). The OBJ and camera of each model are written to OUT_DIR
# once (`konstrukt export`, `--save-camera`); one line per run goes to standard output,
# prefixed with the round, the model's name and the run.
set -euo pipefail
B=$1 LIB=$2 PEER=$3 OUT=$4
shift 4
mkdir -p "$OUT"
for m in "$@"; do
  n=$(basename "$m"); n=${n%.*}; n=${n// /_}
  [ -f "$OUT/$n.obj" ] || "$B" export "$m" --ldraw "$LIB" -o "$OUT/$n.obj" >/dev/null
  [ -f "$OUT/$n.json" ] || "$B" bench raster --scene "$m" --ldraw "$LIB" --frames 1 \
    --save-camera "$OUT/$n.json" >/dev/null
done
for r in $(seq 1 "${ROUNDS:-3}"); do
  for m in "$@"; do
    n=$(basename "$m"); n=${n%.*}; n=${n// /_}
    run=(bench raster --scene "$m" --ldraw "$LIB" --camera "$OUT/$n.json" --threads 2
      --frames "${FRAMES:-10}")
    echo "$r $n on $("$B" "${run[@]}")"
    if [ -n "${BEFORE:-}" ]; then echo "$r $n before $("$BEFORE" "${run[@]}")"; fi
    echo "$r $n keepinner $("$B" "${run[@]}" --keep-inner)"
    echo "$r $n nolod $("$B" "${run[@]}" --no-lod)"
    echo "$r $n off $("$B" "${run[@]}" --no-cull)"
    echo "$r $n llvmpipe $(LP_NUM_THREADS=2 "$PEER" --obj "$OUT/$n.obj" \
      --camera "$OUT/$n.json" --frames "${FRAMES:-10}" 2>/dev/null)"
  done
done
