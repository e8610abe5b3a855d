#!/usr/bin/env bash
# Runs the benchmark commands quoted in docs/BENCHMARKS.md and keeps their outputs in
# ${CPFLOC_BENCH_DIR:-out/benchmarks}. Real data from ${CPFLOC_DATASETS:-../shared/datasets};
# synthetic scenes are generated there too (the Dubrovnik-scale one needs ~4 GB of disk).
# Usage: bash scripts/run_benchmarks.sh [quick|full|scale]   (full adds the Dubrovnik-scale scene
# and the cost-growth plots; CPFLOC_DUBROVNIK_SCENE=DIR uses an existing Dubrovnik-scale scene;
# scale: only the >= 10 M-point map of CPFLOC_10M_SCENE against the Dubrovnik-scale one and the
# small synthetic maps, after a full run has built their models in out/benchmarks).
# Every localize_bench run also measures the floor (bench/pipeline/work_floor.h), the
# full-descriptor baseline and the code before issue 16 (the speed-only switches off) with a
# pose-identity check; the script ends with that check's verdict for every set.
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:-full}
build=${CPFLOC_BUILD_DIR:-build}
data=${CPFLOC_DATASETS:-../shared/datasets}
out=${CPFLOC_BENCH_DIR:-out/benchmarks}
mkdir -p "$out"
cpfloc="$build/src/tools/cpfloc"
bench="$build/bench/pipeline/localize_bench"
log() { echo "== $*" >&2; }
# The speed-only switches of issue 16 off: the quantizer, matching and visibility code before it.
before_issue16="grouped_matching=0,matching_simd=0,visibility_prefetch=0,gather_visibility=0,quantizer_search=0"
: > "$out/pose_check.txt"
# localize_bench arguments of one map with its own scene's queries: scene_args LABEL MODEL SCENE_DIR
scene_args() {
  local q=$3/queries
  printf '%s\n' --model "$2" --label "$1" --queries "$q/queries_with_intrinsics.txt" \
    --features "$q/query_features.db" --reference "$q/reference_poses.txt"
}

run_dataset() {  # name map_dir queries_dir repeats
  local name=$1 map=$2 queries=$3 repeats=$4
  local list="$queries/queries_with_intrinsics.txt"
  log "$name: build"
  /usr/bin/time -f "wall %e s, peak RSS %M KiB" "$cpfloc" -q build --sparse "$map" \
    --database "$map/database.db" --out "$out/$name.cpfm" > "$out/$name.build.txt" 2>&1
  "$cpfloc" inspect "$out/$name.cpfm" > "$out/$name.inspect.txt"
  for focal in known unknown; do
    log "$name: localize_bench --focal $focal"
    local rc=0
    "$bench" --model "$out/$name.cpfm" --queries "$list" --features "$queries/query_features.db" \
      --reference "$queries/reference_poses.txt" --focal "$focal" --repeats "$repeats" \
      --variant "$before_issue16" --baseline-sparse "$map" --baseline-database "$map/database.db" \
      > "$out/$name.latency.$focal.txt" || rc=$?
    if [ "$rc" -ne 0 ] && [ "$rc" -ne 3 ]; then exit "$rc"; fi  # 3: a variant's poses differ
    echo "$name $focal: $(grep -m1 'poses against cpfloc default' "$out/$name.latency.$focal.txt" | sed 's/^ *//')" \
      >> "$out/pose_check.txt"
    log "$name: compare --focal $focal"
    "$cpfloc" -q compare --model "$out/$name.cpfm" --sparse "$map" --database "$map/database.db" \
      --queries "$list" --features "$queries/query_features.db" \
      --reference "$queries/reference_poses.txt" --focal "$focal" > "$out/$name.compare.$focal.txt"
  done
  log "$name: ablation"
  "$cpfloc" -q ablation --model "$out/$name.cpfm" --queries "$list" \
    --features "$queries/query_features.db" --reference "$queries/reference_poses.txt" \
    --focal unknown > "$out/$name.ablation.unknown.txt"
}

synth() {  # dir args...
  local dir=$1; shift
  if [ ! -d "$dir/map" ]; then
    rm -rf "$dir"
    log "synth $dir $*"
    /usr/bin/time -f "wall %e s, peak RSS %M KiB" "$cpfloc" -q synth --out "$dir" "$@" \
      > "$dir.synth.txt" 2>&1
  fi
}

if [ "$mode" = scale ]; then
  big=${CPFLOC_10M_SCENE:?set CPFLOC_10M_SCENE to a scene of >= 10 M points (cpfloc synth --points 10000000 ...)}
  dub=${CPFLOC_DUBROVNIK_SCENE:-$out/synth_dubrovnik}
  if [ ! -f "$out/synth_10m.cpfm" ]; then
    # Its own vocabulary of the automatic size (30,364 words at 10 M points: K grows beyond
    # Dubrovnik's size, docs/BENCHMARKS.md "10 M points"); `--vocabulary-from` the
    # Dubrovnik-scale model would keep the paper's 10,000.
    log "10 M: build (automatic vocabulary; niced)"
    free -g > "$out/synth_10m.free_before.txt"
    /usr/bin/time -f "wall %e s, peak RSS %M KiB" nice -n 10 "$cpfloc" -q build --sparse "$big/map" \
      --database "$big/map/database.db" --threads 2 \
      --out "$out/synth_10m.cpfm" > "$out/synth_10m.build.txt" 2>&1
  fi
  "$cpfloc" inspect "$out/synth_10m.cpfm" > "$out/synth_10m.inspect.txt"
  "$build/bench/model/open_bench" --open "$out/synth_10m.cpfm" --repeats 15 > "$out/synth_10m.open.txt"
  # One loop over the four synthetic maps (each with its own queries): the 10 M median against
  # the Dubrovnik-scale one, and the map-size growth plot extended to 10 M points.
  log "10 M against Dubrovnik scale and the smaller synthetic maps, one loop"
  mapfile -t maps < <(scene_args synth_small "$out/synth_small.cpfm" "$out/synth_small"
                      scene_args synth_medium "$out/synth_medium.cpfm" "$out/synth_medium"
                      scene_args synth_dubrovnik "$out/synth_dubrovnik.cpfm" "$dub"
                      scene_args synth_10m "$out/synth_10m.cpfm" "$big")
  /usr/bin/time -f "wall %e s, peak RSS %M KiB" -o "$out/scale_10m.time.txt" \
    "$bench" --focal known --repeats 3 "${maps[@]}" --json "$out/scale_10m.json" \
    --plot "$out/growth_map_size_10m" --plot-title "synthetic maps" > "$out/scale_10m.txt"
  log "outputs in $out (synth_10m.*, scale_10m.*, growth_map_size_10m.*)"
  exit 0
fi

run_dataset castle "$data/strecha_castle_p30/map" "$data/strecha_castle_p30/queries" 5
run_dataset castle_p19 "$data/strecha_castle_p30/map" "$data/strecha_castle_p19_on_p30/queries" 5
run_dataset fountain "$data/strecha_fountain_p11/map" "$data/strecha_fountain_p11/queries" 5
run_dataset south_building "$data/south_building/map" "$data/south_building/queries" 3

synth "$out/synth_small"
run_dataset synth_small "$out/synth_small/map" "$out/synth_small/queries" 3
synth "$out/synth_medium" --points 200000 --images 600 --queries 50 --features-per-query 5000 \
  --descriptor-source "$data/strecha_castle_p30/map/database.db"
run_dataset synth_medium "$out/synth_medium/map" "$out/synth_medium/queries" 1
if [ "$mode" = full ]; then
  dub=${CPFLOC_DUBROVNIK_SCENE:-$out/synth_dubrovnik}
  dub_synth=(--points 1890000 --images 6044 --track-length 5 --features-per-query 5000
             --descriptor-source "$data/strecha_castle_p30/map/database.db")
  [ -d "$dub/map" ] || synth "$dub" "${dub_synth[@]}" --queries 100
  run_dataset synth_dubrovnik "$dub/map" "$dub/queries" 1
  "$build/bench/model/open_bench" --open "$out/synth_dubrovnik.cpfm" --repeats 15 \
    > "$out/synth_dubrovnik.open.txt"
  # Cost growth (issue 16): latency against map size (each scene with its own queries, all in
  # one loop) and against keypoints per query (20 Dubrovnik-scale queries of 20,000 keypoints,
  # cut to fewer), one PNG each.
  log "growth: map size"
  mapfile -t maps < <(scene_args synth_small "$out/synth_small.cpfm" "$out/synth_small"
                      scene_args synth_medium "$out/synth_medium.cpfm" "$out/synth_medium"
                      scene_args synth_dubrovnik "$out/synth_dubrovnik.cpfm" "$dub")
  "$bench" --focal known --repeats 3 "${maps[@]}" \
    --json "$out/growth_map_size.json" --plot "$out/growth_map_size" --plot-title "synthetic maps" \
    > "$out/growth_map_size.txt"
  if [ ! -d "$out/dub_q20k/queries" ]; then
    rm -rf "$out/dub_q20k"
    log "synth 20 queries of 20,000 keypoints for the Dubrovnik-scale map"
    "$cpfloc" -q synth --out "$out/dub_q20k" "${dub_synth[@]/5000/20000}" --queries 20 --queries-only \
      > "$out/dub_q20k.synth.txt" 2>&1
  fi
  log "growth: keypoints per query"
  "$bench" --focal known --repeats 3 --model "$out/synth_dubrovnik.cpfm" --label synth_dubrovnik \
    --queries "$out/dub_q20k/queries/queries_with_intrinsics.txt" \
    --features "$out/dub_q20k/queries/query_features.db" --reference "$out/dub_q20k/queries/reference_poses.txt" \
    --keypoints 1000,2000,5000,10000,20000 --json "$out/growth_keypoints.json" \
    --plot "$out/growth_keypoints" --plot-title "Dubrovnik-scale map" > "$out/growth_keypoints.txt"
fi
log "pose check (speed-only switches of issue 16 off vs on, every set and focal mode):"
cat "$out/pose_check.txt" >&2
if grep -q DIFFERENT "$out/pose_check.txt"; then
  log "ACCURACY CHANGED: some set's poses differ by more than 1 mm / 0.001 deg"
  exit 1
fi
log "accuracy unchanged: identical poses (within 1 mm, 0.001 deg) on every set"
log "outputs in $out"
