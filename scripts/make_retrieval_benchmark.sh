#!/usr/bin/env bash
# The cross-domain retrieval benchmark of issue 4 (seed §2.6 setting, SHREC'09-style partial queries), reproducibly:
# per category of the database folder SRC (one sub-folder per category of meshes), QPC models are held out as
# queries — the first QPC files in the order of sha256("SEED/category/file") — and the rest are indexed. Each
# held-out model is scanned with `mrf3d scan` (Kinect-class noise, 2–4 partial views, the count and the scan seed
# derived from the same hash), so no query object is ever in the index.
# Layout written: OUT/db/<category>/<model> (symbolic links to SRC) and OUT/queries/<category>/<stem>_scan.ply.
# Usage: scripts/make_retrieval_benchmark.sh [SRC] [OUT] [SEED] [QPC] [path/to/mrf3d]
set -euo pipefail
SRC=${1:-${MRF3D_DATA:-/work/shared/data}/meshes/shapedb_infomr}
OUT=${2:-out/retrieval_benchmark}
SEED=${3:-1}
QPC=${4:-2}
MRF3D=${5:-build/mrf3d}
[ -d "$SRC" ] || { echo "error: $SRC is not a folder" >&2; exit 1; }
rm -rf "$OUT.tmp" && mkdir -p "$OUT.tmp/db" "$OUT.tmp/queries"
SRC_ABS=$(cd "$SRC" && pwd)
for dir in "$SRC_ABS"/*/; do
  cat=$(basename "$dir")
  mapfile -t ordered < <(for f in "$dir"*; do
    [ -f "$f" ] || continue
    name=$(basename "$f")
    printf '%s %s\n' "$(printf '%s/%s/%s' "$SEED" "$cat" "$name" | sha256sum | cut -c1-16)" "$name"
  done | sort | cut -d' ' -f2)
  [ "${#ordered[@]}" -gt "$QPC" ] || { echo "error: $dir has ${#ordered[@]} models, need more than $QPC" >&2; exit 1; }
  mkdir -p "$OUT.tmp/db/$cat" "$OUT.tmp/queries/$cat"
  for i in "${!ordered[@]}"; do
    name=${ordered[$i]}
    if [ "$i" -lt "$QPC" ]; then
      h=$(printf 'scan/%s/%s/%s' "$SEED" "$cat" "$name" | sha256sum | cut -c1-8)
      views=$((2 + 0x$h % 3))
      seed=$((0x$h))
      "$MRF3D" scan --mesh "$dir$name" --views "$views" --seed "$seed" --out "$OUT.tmp/queries/$cat/${name%.*}_scan.ply" \
        --json > /dev/null
      echo "query  $cat/$name  ($views views, seed $seed)"
    else
      ln -s "$dir$name" "$OUT.tmp/db/$cat/$name"
    fi
  done
done
rm -rf "$OUT" && mv "$OUT.tmp" "$OUT"
echo "benchmark in $OUT: $(find "$OUT/db" -type l | wc -l) database models, $(find "$OUT/queries" -type f | wc -l) queries"
