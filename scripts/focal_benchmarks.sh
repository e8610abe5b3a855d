#!/usr/bin/env bash
# The unknown focal against the field of view (issue 17; docs/BENCHMARKS.md "Unknown focal at
# narrow fields of view"): the field of view is the knob pushed until the pose degrades.
# Outputs under ${CPFLOC_BENCH_DIR:-out/hard_benchmarks}. Run by hand (minutes, not CI); also
# reached as `scripts/hard_benchmarks.sh focal|crops|before_after`.
# Usage: bash scripts/focal_benchmarks.sh [all|focal|crops|before_after]   (default: all = focal +
# crops; before_after needs CPFLOC_BASE_BUILD)
set -euo pipefail
cd "$(dirname "$0")/.."
section=${1:-all}
build=${CPFLOC_BUILD_DIR:-build}
out=${CPFLOC_BENCH_DIR:-out/hard_benchmarks}
mkdir -p "$out"
cpfloc="$build/src/tools/cpfloc"
log() { echo "== $*" >&2; }

# --- Unknown focal against the field of view (issue 17) -------------------------------------
# Synthetic queries at focal lengths from 0.7x to 8x the image width (71 deg down to 7 deg
# horizontal FOV), at 300 and 5,000 features per query and 0.5 / 1.5 px keypoint noise. The
# map keeps its 1,400 px camera; a query with a longer focal is moved back along its optical
# axis so that it sees the same footprint (synth --query-focal), so every FOV keeps about as
# many inliers and only the geometry changes. Known focal, unknown focal and unknown focal with
# a +-5 % prior run in one process per scene, interleaved per query (focal_sweep).
# FOCAL_SWEEP_QUERIES (default 40) queries per scene; FOCAL_SWEEP_BIN overrides the sweep binary;
# FOCAL_SWEEP_BASE_BIN also runs another revision's sweep on every scene (rows_base.tsv), for
# before / after curves on the same scenes in the same run.
focal_sweep() {
  local sweep=${FOCAL_SWEEP_BIN:-$build/bench/pipeline/focal_sweep}
  local queries=${FOCAL_SWEEP_QUERIES:-40}
  local width=1600 dir="$out/focal_sweep"
  local rows=${FOCAL_SWEEP_ROWS:-$dir/rows.tsv}
  mkdir -p "$dir"
  rm -f "$rows" "$dir/rows_base.tsv"
  for noise in 0.5 1.5; do
    local model="$dir/map_noise$noise.cpfm" map_points=""
    for features in 300 5000; do
      for factor in 0.7 1 1.5 2 3 4 5.2 8; do
        local focal fov scene="$dir/scene"
        focal=$(awk -v k="$factor" -v w="$width" 'BEGIN { printf "%.1f", k * w }')
        fov=$(awk -v k="$factor" 'BEGIN { printf "%.1f", 2 * atan2(1, 2 * k) * 180 / 3.14159265358979 }')
        log "focal sweep: noise $noise px, $features features, query focal $focal px ($fov deg)"
        rm -rf "$scene"
        "$cpfloc" -q synth --out "$scene" --queries "$queries" --features-per-query "$features" \
          --keypoint-noise "$noise" --query-focal "$focal" > /dev/null
        # The map does not depend on the queries: build it once per noise level, and check.
        local points
        points=$(md5sum < "$scene/map/points3D.txt")
        if [[ ! -f "$model" ]]; then
          "$cpfloc" -q build --sparse "$scene/map" --database "$scene/map/database.db" \
            --out "$model" > "$dir/build_noise$noise.txt" 2>&1
          map_points=$points
        elif [[ -n "$map_points" && "$points" != "$map_points" ]]; then
          echo "focal sweep: the map changed with the query options" >&2
          exit 1
        fi
        map_points=$points
        nice -n 10 "$sweep" run --model "$model" --queries "$scene/queries/queries_with_intrinsics.txt" \
          --features "$scene/queries/query_features.db" \
          --reference "$scene/queries/reference_poses.txt" --rows "$rows" --fov-deg "$fov" \
          --features-per-query "$features" --noise "$noise" --prior 0.05
        if [[ -n "${FOCAL_SWEEP_BASE_BIN:-}" ]]; then  # the other revision, same scene, same run
          nice -n 10 "$FOCAL_SWEEP_BASE_BIN" run --model "$model" \
            --queries "$scene/queries/queries_with_intrinsics.txt" \
            --features "$scene/queries/query_features.db" \
            --reference "$scene/queries/reference_poses.txt" --rows "$dir/rows_base.tsv" \
            --fov-deg "$fov" --features-per-query "$features" --noise "$noise" --prior 0.05
        fi
      done
    done
    rm -f "$model"
  done
  rm -rf "$dir/scene"
  "$sweep" plot --rows "$rows" --out "$dir" > "$dir/table.md"
  if [[ -f "$dir/rows_base.tsv" ]]; then
    mkdir -p "$dir/base"
    "$sweep" plot --rows "$dir/rows_base.tsv" --out "$dir/base" > "$dir/base/table.md"
  fi
  log "focal sweep: $dir/table.md, $dir/focal_sweep_*.png"
}

# --- Unknown focal on real photographs at narrow fields of view (issue 17) -------------------
# Every query of castle, castle_p19, fountain and south_building becomes 8 virtual telephoto
# views (focal_sweep --crop-fov: the camera turned towards a 4 x 2 grid of window centres, the
# keypoints undistorted and turned, a pinhole camera with the query's focal and a narrower
# image), at 30, 20, 15, 11.4 and 8 degrees horizontal field of view.
real_crops() {
  local sweep=${FOCAL_SWEEP_BIN:-$build/bench/pipeline/focal_sweep}
  local data=${CPFLOC_DATASETS:-../shared/datasets} dir="$out/focal_crops"
  local rows=${FOCAL_CROPS_ROWS:-$dir/rows.tsv}
  mkdir -p "$dir"
  rm -f "$rows"
  for entry in castle:strecha_castle_p30:strecha_castle_p30 castle_p19:strecha_castle_p30:strecha_castle_p19_on_p30 \
               fountain:strecha_fountain_p11:strecha_fountain_p11 south_building:south_building:south_building; do
    IFS=: read -r name map_set query_set <<< "$entry"
    local map="$data/$map_set/map" queries="$data/$query_set/queries" model="$dir/$map_set.cpfm"
    [[ -f "$model" ]] || "$cpfloc" -q build --sparse "$map" --database "$map/database.db" --out "$model" \
      > "$dir/$map_set.build.txt" 2>&1
    for fov in 30 20 15 11.4 8; do
      log "real crops: $name at $fov deg"
      nice -n 10 "$sweep" run --model "$model" --queries "$queries/queries_with_intrinsics.txt" \
        --features "$queries/query_features.db" --reference "$queries/reference_poses.txt" \
        --rows "$rows" --fov-deg "$fov" --features-per-query 0 --noise 0 --prior 0.05 \
        --crop-fov "$fov" --crops 8
    done
  done
  rm -f "$dir"/*.cpfm
  "$sweep" plot --rows "$rows" --out "$dir" > "$dir/table.md"
  log "real crops: $dir/table.md, $dir/focal_sweep_*.png"
}

# --- Before / after at the normal field of view (issue 17) ----------------------------------
# CPFLOC_BASE_BUILD: the build directory of the revision to compare with (e.g. the fork point:
# `git archive <rev> | tar -x -C out/base` and a Release build in out/base/build). Both
# revisions' localize_bench run on the same models, alternating, known and unknown focal.
before_after() {
  local base=${CPFLOC_BASE_BUILD:?set CPFLOC_BASE_BUILD to the build directory of the other revision}
  local data=${CPFLOC_DATASETS:-../shared/datasets} dir="$out/before_after"
  mkdir -p "$dir"
  rm -rf "$dir/synth_small"
  "$cpfloc" -q synth --out "$dir/synth_small" > /dev/null
  echo "| data | focal | before: localized, position median / max, focal range | after |"
  echo "|---|---|---|---|"
  for entry in castle:$data/strecha_castle_p30/map:$data/strecha_castle_p30/queries \
               castle_p19:$data/strecha_castle_p30/map:$data/strecha_castle_p19_on_p30/queries \
               fountain:$data/strecha_fountain_p11/map:$data/strecha_fountain_p11/queries \
               south_building:$data/south_building/map:$data/south_building/queries \
               synth_small:$dir/synth_small/map:$dir/synth_small/queries; do
    IFS=: read -r name map queries <<< "$entry"
    local model="$dir/$(basename "$(dirname "$map")").cpfm"
    [[ -f "$model" ]] || "$cpfloc" -q build --sparse "$map" --database "$map/database.db" --out "$model" \
      > "$dir/$name.build.txt" 2>&1
    for focal in unknown known; do
      local row="| $name | $focal |"
      for revision in before after; do
        local bench=$build/bench/pipeline/localize_bench
        [[ $revision == before ]] && bench=$base/bench/pipeline/localize_bench
        log "before / after: $name, $focal focal, $revision"
        "$bench" --model "$model" --queries "$queries/queries_with_intrinsics.txt" \
          --features "$queries/query_features.db" --reference "$queries/reference_poses.txt" \
          --focal "$focal" --repeats 1 > "$dir/$name.$focal.$revision.txt"
        local line focal_line
        line=$(grep -A1 "== cpfloc default" "$dir/$name.$focal.$revision.txt" | head -1)
        focal_line=$(grep -A1 "== cpfloc default" "$dir/$name.$focal.$revision.txt" | tail -1)
        row="$row $(sed -E 's/.*localized ([0-9]+\/[0-9]+).*position error median ([0-9.]+) cm \/ max ([0-9.]+) cm.*/\1, \2 \/ \3 cm/' <<< "$line"),"
        row="$row $(sed -E 's/.*focal median ([0-9.]+) px, min ([0-9.]+), max ([0-9.]+).*/f \2-\3/' <<< "$focal_line") |"
      done
      echo "$row"
    done
  done | tee "$dir/table.md"
  rm -f "$dir"/*.cpfm
  rm -rf "$dir/synth_small"
}

case "$section" in
  all) focal_sweep; real_crops ;;
  focal) focal_sweep ;;
  crops) real_crops ;;
  before_after) before_after ;;
  *) echo "usage: $0 [all|focal|crops|before_after]" >&2; exit 2 ;;
esac
