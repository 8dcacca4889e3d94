#!/usr/bin/env bash
# The README's demo, on data embedded in the repository: simulate a user's depth-sensor scan of a real mesh
# (3 noisy partial Kinect-class views, fused), then report how close and how complete the scan is.
# Usage: scripts/demo.sh [path/to/mrf3d]
set -euo pipefail
cd "$(dirname "$0")/.."
MRF3D=${1:-build/mrf3d}
OUT=out/demo
MESH=data/embedded/meshes/milk.ply
mkdir -p "$OUT"

echo "== 1. scan: 3 noisy partial views of $MESH (a 25 cm milk carton), fused into a TSDF mesh"
"$MRF3D" scan --mesh "$MESH" --views 3 --size 0.25 --seed 7 --out "$OUT/milk_scan.ply"
echo
echo "== 2. compare the scan with its source (A = source, B = scan; tolerance 1 % of the source's diagonal)"
"$MRF3D" compare "$MESH" "$OUT/milk_scan.ply" --seed 7 --json > "$OUT/milk_compare.json"
python3 - "$OUT/milk_compare.json" <<'PY' 2>/dev/null || cat "$OUT/milk_compare.json"
import json, sys
r = json.load(open(sys.argv[1]))
print(f"  accuracy         : {r['mean_b_to_a']*1000:.2f} mm mean distance from the scan to the source")
print(f"  Chamfer distance : {r['chamfer']*1000:.2f} mm symmetric ({r['chamfer_relative']*100:.2f} % of the diagonal; counts unseen parts)")
print(f"  Hausdorff        : {r['hausdorff']*1000:.2f} mm")
print(f"  coverage         : {r['coverage']*100:.1f} % of the source within {r['tolerance']*1000:.2f} mm of the scan")
PY
echo
echo "== 3. capture: a 40-frame hand-held orbit (depth + colour), then fuse it with ICP tracking"
"$MRF3D" capture "$MESH" --mode orbit --frames 40 --size 0.25 --seed 7 --out "$OUT/milk_orbit"
"$MRF3D" fuse "$OUT/milk_orbit" --track --out "$OUT/milk_orbit_fused.ply"
echo
echo "== 4. retrieval (seed ch. 2): index 3 procedural shapes of each of 4 categories, scan held-out ones, search"
python3 scripts/make_demo_shapes.py "$OUT/shapes" 4 1
rm -rf "$OUT/retrieval_db" && mkdir -p "$OUT/retrieval_db"
for dir in "$OUT"/shapes/*/; do
  cat=$(basename "$dir")
  mkdir -p "$OUT/retrieval_db/$cat"
  cp "$dir$cat"[012].obj "$OUT/retrieval_db/$cat/"      # variant 3 of each category stays out of the index
done
"$MRF3D" index build --db "$OUT/retrieval_db" --out "$OUT/shapes.idx" --trees 32 --seed 7
for cat in ring table; do
  "$MRF3D" scan --mesh "$OUT/shapes/$cat/${cat}3.obj" --views 3 --seed 7 --out "$OUT/${cat}3_scan.ply" --json > /dev/null
  echo "-- query: a 3-view noisy scan of ${cat}3 (a $cat not in the index)"
  "$MRF3D" retrieve --index "$OUT/shapes.idx" "$OUT/${cat}3_scan.ply" --top 5
done
echo "-- query: the milk-carton scan of step 1 (no carton in the index; box would be the right answer — the RTF unary still misses it, see issue 4)"
"$MRF3D" retrieve --index "$OUT/shapes.idx" "$OUT/milk_scan.ply" --top 5
echo
echo "== 5. restoration (seed ch. 5): EPLL denoising of a living-room frame at sigma 25, exact vs the indexed prior"
# A small component index (one depth-10 tree per beta of sigma 25) trained on another frame of the same room; the
# benchmark index is trained on train400 (data/priors/README.md). The shipped prior is data/priors/epll_k200.gmm.
"$MRF3D" gmm index --prior data/priors/epll_k200.gmm --images data/embedded/images/00003.jpg --crop 128 \
  --sigmas 25 --patches-per-tree 20000 --depth 10 --seed 7 --out "$OUT/demo.epll-index" --json > /dev/null
rm -rf "$OUT/restore_img" && mkdir -p "$OUT/restore_img" && cp data/embedded/images/00000.jpg "$OUT/restore_img/"
"$MRF3D" eval restore --images "$OUT/restore_img" --crop 128 --sigma 25 --prior data/priors/epll_k200.gmm \
  --index "$OUT/demo.epll-index" --methods exact,indexed-shortlist --seed 7 --out "$OUT/restore" --json \
  > "$OUT/restore.json"
python3 - "$OUT/restore.json" <<'PY' 2>/dev/null || cat "$OUT/restore.json"
import json, sys
r = json.load(open(sys.argv[1]))
m = r["mean"][0]
print(f"  noisy input         : {m['psnr_input']:.2f} dB (128x128 grey centre crop of 00000.jpg, sigma 25)")
for name, v in m["methods"].items():
    extra = f", {v['speedup_vs_exact']:.0f}x faster than exact" if "speedup_vs_exact" in v else ""
    print(f"  {name:<20}: {v['psnr']:.2f} dB, SSIM {v['ssim']:.3f}, {v['seconds']:.2f} s{extra}")
PY
echo
echo "== 6. garment pose (seed ch. 4): a procedural flat T-shirt hung by each of its grasp points in Bullet, then held"
echo "   test poses (another material, the held point moved, Kinect noise) turned and fused, and recognised"
python3 scripts/make_demo_garment.py "$OUT/tshirt.obj"
rm -rf "$OUT/garment"
"$MRF3D" eval garment --mesh "$OUT/tshirt.obj" --scale 1 --category tshirt --out "$OUT/garment" --test-poses 8 \
  --calibration-poses 2 --frames 24 --voxels-per-metre 64 --materials soft --settle-speed 0.05 --known-rotation \
  --views 12 --seed 7 --json > "$OUT/garment.json"
python3 - "$OUT/garment.json" <<'PY' 2>/dev/null || cat "$OUT/garment.json"
import json, sys
r = json.load(open(sys.argv[1]))
print(f"  database            : {r['database_entries']} simulated poses ({r['grasp_points']} grasp points)")
for m in r["methods"]:
    print(f"  {m['method']:<20}: mean / median geodesic error {m['mean_error_m']*100:.1f} / "
          f"{m['median_error_m']*100:.1f} cm over {r['test_captures']} test captures, {m['mean_seconds']*1000:.1f} ms each")
PY
echo
echo "Outputs are in $OUT/ (PLY meshes open in MeshLab or Open3D)."
