#!/usr/bin/env bash
# Runs the benchmark commands quoted in docs/BENCHMARKS.md and keeps their outputs in
# ${CPFLOC_BENCH_DIR:-out/benchmarks}. Real data from ${CPFLOC_DATASETS:-../shared/datasets};
# synthetic scenes are generated there too (the Dubrovnik-scale one needs ~4 GB of disk).
# Usage: bash scripts/run_benchmarks.sh [quick|full]   (full adds the Dubrovnik-scale scene)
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

run_dataset() {  # name map_dir queries_dir repeats
  local name=$1 map=$2 queries=$3 repeats=$4
  local list="$queries/queries_with_intrinsics.txt"
  log "$name: build"
  /usr/bin/time -f "wall %e s, peak RSS %M KiB" "$cpfloc" -q build --sparse "$map" \
    --database "$map/database.db" --out "$out/$name.cpfm" > "$out/$name.build.txt" 2>&1
  "$cpfloc" inspect "$out/$name.cpfm" > "$out/$name.inspect.txt"
  for focal in known unknown; do
    log "$name: localize_bench --focal $focal"
    "$bench" --model "$out/$name.cpfm" --queries "$list" --features "$queries/query_features.db" \
      --reference "$queries/reference_poses.txt" --focal "$focal" --repeats "$repeats" \
      > "$out/$name.latency.$focal.txt"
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
  synth "$out/synth_dubrovnik" --points 1890000 --images 6044 --track-length 5 --queries 100 \
    --features-per-query 5000 --descriptor-source "$data/strecha_castle_p30/map/database.db"
  run_dataset synth_dubrovnik "$out/synth_dubrovnik/map" "$out/synth_dubrovnik/queries" 1
  "$build/bench/model/open_bench" --open "$out/synth_dubrovnik.cpfm" --repeats 15 \
    > "$out/synth_dubrovnik.open.txt"
fi
log "outputs in $out"
