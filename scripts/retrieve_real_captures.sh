#!/usr/bin/env bash
# Retrieves with the real depth-sensor captures of $MRF3D_DATA/meshes (issue 4, item 6): the single-view clouds of
# good_descriptor (bottle, bowl, plate) and pcl_test (milk carton), and good_descriptor's scanned camera mesh. Only
# bottle has a category in shapedb_infomr (Bottle); for it the ranks of the first Bottle models are printed too.
# Usage: scripts/retrieve_real_captures.sh INDEX [MRF3D_BINARY]
set -euo pipefail
index=${1:?usage: retrieve_real_captures.sh INDEX [MRF3D_BINARY]}
mrf3d=${2:-build/mrf3d}
data=${MRF3D_DATA:-../shared/data}/meshes
captures=("$data/good_descriptor/point_cloud/bottle.pcd" "$data/good_descriptor/point_cloud/bowl.pcd"
  "$data/good_descriptor/point_cloud/plate.pcd" "$data/good_descriptor/point_cloud/camera.ply"
  "$data/pcl_test/test/milk.pcd")
for capture in "${captures[@]}"; do
  [ -f "$capture" ] || { echo "retrieve_real_captures.sh: $capture not found (set MRF3D_DATA)" >&2; exit 1; }
  for lambda in 1 0.9; do
    echo "== $(basename "$capture"), lambda $lambda"
    "$mrf3d" retrieve --index "$index" "$capture" --top 5 --lambda "$lambda"
  done
done
for lambda in 1 0.9; do
  echo "== bottle.pcd, lambda $lambda: ranks of the first three Bottle models"
  "$mrf3d" retrieve --index "$index" "${captures[0]}" --top 100000 --lambda "$lambda" |
    awk '$2 == "Bottle" && n++ < 3 { print "   rank " $1 ": " $3 }'
done
