#!/usr/bin/env bash
# Registers the queries of a dataset (layout of ../shared/datasets/strecha_castle_p30) with COLMAP
# itself (CPU), times it per query, evaluates it with `cpfloc eval`, and prints it beside
# cpfloc's own result on the same queries: the accuracy difference and the speed ratio.
#
#   scripts/colmap_baseline.sh DATASET_DIR [WORK_DIR]
#
# Steps: copy the map database; extract SIFT of each query image into it with the query's
# intrinsics from queries_with_intrinsics.txt (fixed); match every query against every map
# image (matches_importer over an explicit pair list, geometric verification included);
# `colmap image_registrator` registers the queries into the map model, which stays fixed
# otherwise (no bundle adjustment). The time per query is the wall time of the three COLMAP
# steps divided by the number of queries. Needs Debian's `colmap` (apt-get install colmap) and
# a built `cpfloc` (CPFLOC, default build/src/tools/cpfloc). Optional: not part of the tests.
set -euo pipefail

DATASET=${1:?usage: colmap_baseline.sh DATASET_DIR [WORK_DIR]}
WORK=${2:-$(mktemp -d /tmp/cpfloc-colmap-baseline.XXXXXX)}
CPFLOC=${CPFLOC:-$(cd "$(dirname "$0")/.." && pwd)/build/src/tools/cpfloc}
COLMAP=${COLMAP:-colmap}
THREADS=${THREADS:-2}
export QT_QPA_PLATFORM=${QT_QPA_PLATFORM:-offscreen}

command -v "$COLMAP" >/dev/null || { echo "colmap not found: apt-get install colmap" >&2; exit 1; }
[ -x "$CPFLOC" ] || { echo "cpfloc binary not found at $CPFLOC (set CPFLOC)" >&2; exit 1; }
QUERIES="$DATASET/queries/queries_with_intrinsics.txt"
REFERENCE="$DATASET/queries/reference_poses.txt"
mkdir -p "$WORK/sparse_in" "$WORK/registered" "$WORK/registered_txt"
cp "$DATASET/map/database.db" "$WORK/database.db"
chmod u+w "$WORK/database.db"
cp "$DATASET"/map/cameras.txt "$DATASET"/map/images.txt "$DATASET"/map/points3D.txt "$WORK/sparse_in/"
NUM_QUERIES=$(grep -cv '^\s*\(#\|$\)' "$QUERIES")

now() { date +%s.%N; }
start=$(now)

# 1. Features of each query with its own (fixed) intrinsics.
while read -r name model width height params; do
  [[ -z "$name" || "$name" == \#* ]] && continue
  echo "$name" > "$WORK/one_image.txt"
  "$COLMAP" feature_extractor --database_path "$WORK/database.db" \
    --image_path "$DATASET/queries/images" --image_list_path "$WORK/one_image.txt" \
    --ImageReader.camera_model "$model" --ImageReader.camera_params "$(echo "$params" | tr ' ' ',')" \
    --ImageReader.single_camera 1 --SiftExtraction.use_gpu 0 \
    --SiftExtraction.num_threads "$THREADS" > "$WORK/extract.log" 2>&1
done < "$QUERIES"
extracted=$(now)

# 2. Every query against every map image.
: > "$WORK/pairs.txt"
while read -r name _; do
  [[ -z "$name" || "$name" == \#* ]] && continue
  while read -r map_image; do
    [ -n "$map_image" ] && echo "$name $map_image" >> "$WORK/pairs.txt"
  done < "$DATASET/map/map_image_list.txt"
done < "$QUERIES"
"$COLMAP" matches_importer --database_path "$WORK/database.db" --match_list_path "$WORK/pairs.txt" \
  --match_type pairs --SiftMatching.use_gpu 0 --SiftMatching.num_threads "$THREADS" > "$WORK/match.log" 2>&1
matched=$(now)

# 3. Registration into the fixed map.
"$COLMAP" image_registrator --database_path "$WORK/database.db" --input_path "$WORK/sparse_in" \
  --output_path "$WORK/registered" > "$WORK/register.log" 2>&1
registered=$(now)
"$COLMAP" model_converter --input_path "$WORK/registered" --output_path "$WORK/registered_txt" \
  --output_type TXT > /dev/null 2>&1

# images.txt: IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, then a points line.
awk 'NR==FNR { if ($1 !~ /^#/ && NF) want[$1] = 1; next }
     /^#/ { next }
     { if (pose_line) { pose_line = 0; next }
       pose_line = 1
       if ($10 in want) print $10, $2, $3, $4, $5, $6, $7, $8 }' \
  "$QUERIES" "$WORK/registered_txt/images.txt" > "$WORK/colmap_results.txt"

colmap_ms=$(echo "($registered - $start) * 1000 / $NUM_QUERIES" | bc -l)
printf 'COLMAP: %d / %d queries registered; %.0f ms per query (extract %.1f s, match %.1f s, register %.1f s)\n' \
  "$(wc -l < "$WORK/colmap_results.txt")" "$NUM_QUERIES" "$colmap_ms" \
  "$(echo "$extracted - $start" | bc -l)" "$(echo "$matched - $extracted" | bc -l)" \
  "$(echo "$registered - $matched" | bc -l)"

# cpfloc on the same queries, with the features COLMAP extracted for the map (query DB).
"$CPFLOC" -q build --sparse "$DATASET/map" --database "$DATASET/map/database.db" --out "$WORK/model.cpfm" > /dev/null
"$CPFLOC" -q localize --model "$WORK/model.cpfm" --queries "$QUERIES" \
  --features "$DATASET/queries/query_features.db" --out "$WORK/cpfloc_results.txt" \
  --diagnostics "$WORK/cpfloc_diagnostics.jsonl" > /dev/null
"$CPFLOC" eval --results "$WORK/cpfloc_results.txt" --label cpfloc --diagnostics "$WORK/cpfloc_diagnostics.jsonl" \
  --results "$WORK/colmap_results.txt" --label "COLMAP image_registrator" \
  --reference "$REFERENCE" --queries "$QUERIES" --plots "$WORK/plots" | tee "$WORK/eval.txt"
"$CPFLOC" eval --results "$WORK/cpfloc_results.txt" --diagnostics "$WORK/cpfloc_diagnostics.jsonl" \
  --reference "$REFERENCE" --queries "$QUERIES" --json > "$WORK/cpfloc_eval.json"
"$CPFLOC" eval --results "$WORK/colmap_results.txt" --reference "$REFERENCE" --queries "$QUERIES" \
  --json > "$WORK/colmap_eval.json"
python3 - "$WORK" "$colmap_ms" <<'PY'
import json, sys
work, colmap_ms = sys.argv[1], float(sys.argv[2])
ours = json.load(open(f"{work}/cpfloc_eval.json"))["evaluations"][0]
theirs = json.load(open(f"{work}/colmap_eval.json"))["evaluations"][0]
ours_ms = ours.get("median_total_ms") or float("nan")
def med(e): return e["position_error_m"]["q50"]
print(f"median position error: cpfloc {med(ours)} m, COLMAP {med(theirs)} m; "
      f"difference {med(ours) - med(theirs):+.4f} m" if med(ours) is not None and med(theirs) is not None
      else "median position error: n/a")
print(f"time per query: cpfloc {ours_ms:.1f} ms (localization only, features given), COLMAP {colmap_ms:.0f} ms "
      f"(extraction + matching + registration); speed ratio {colmap_ms / ours_ms:.0f}x")
PY
echo "work folder: $WORK"
