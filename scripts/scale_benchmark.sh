#!/usr/bin/env bash
# Localization of real queries in maps of growing size (docs/BENCHMARKS.md, "Scale with
# real-descriptor distractors"): the query scene alone; merged with the other real scenes; then
# with synthetic distractor reconstructions from `cpfloc synth` whose descriptors are seeded from
# a real database, up to >= 2 M and >= 5 M points. Every map is one `cpfloc build` of several
# reconstructions (the query scene first, so its reference poses stay valid), and all maps of a
# series are measured by one localize_bench run (both focal modes, interleaved repeats), which
# prints the table and writes JSON and PNG plots.
#
# Two series, because a distractor must not be seeded from the query scene's own database (it
# would copy that scene's descriptors):
#   castle          castle | + fountain, south_building | + synth 0.2 M | + 1.8 M | + 3 M
#                   (distractors seeded from south_building's database; castle and castle-P19
#                   queries)
#   south_building  south_building | + castle, fountain | the same sizes, seeded from castle's
#
# Usage: bash scripts/scale_benchmark.sh [castle|south_building|all]     (default all)
# Environment: CPFLOC_BUILD_DIR (build), CPFLOC_DATASETS (../shared/datasets),
#   CPFLOC_SCALE_DIR (out/scale), CPFLOC_SCALE_REPEATS (3), CPFLOC_SCALE_KEEP=1 keeps the
#   synthetic scenes and the two largest models (deleted after each series by default).
# Cost on the 2-core machine of docs/BENCHMARKS.md: 7 min per series on a quiet day (load ~1.3,
# 2026-12-25); 42-50 min on a busy one (load 7-14), most of it the 3 M-point synthesis (13-18 min) and the 5 M-point build (11 min),
# both under `nice`; peak disk ~5.1 GB per series (synthetic scenes 0.19 + 1.7 + 2.8 GB in binary
# COLMAP without outlier keypoints, models 0.4 GB); peak RAM 5.7 GB (the 5 M-point build). Not
# run in CI.
set -euo pipefail
cd "$(dirname "$0")/.."
series=${1:-all}
build=${CPFLOC_BUILD_DIR:-build}
data=${CPFLOC_DATASETS:-../shared/datasets}
out=${CPFLOC_SCALE_DIR:-out/scale}
repeats=${CPFLOC_SCALE_REPEATS:-3}
keep=${CPFLOC_SCALE_KEEP:-0}
cpfloc="$build/src/tools/cpfloc"
bench="$build/bench/pipeline/localize_bench"
heavy=(nice -n 10)
log() { echo "== $(date +%H:%M:%S) $*" >&2; }
mkdir -p "$out"

castle=$data/strecha_castle_p30
castle_p19=$data/strecha_castle_p19_on_p30
fountain=$data/strecha_fountain_p11
south=$data/south_building

# Distractor reconstructions: name points images. Sizes chain to >= 2 M and >= 5 M points with
# the real scenes (14k + 6k + 24k). Track length 5 and ~313 points per image as synth_dubrovnik.
# No outlier keypoints: the build reads only the tracks' descriptors, so they would only cost disk.
# CPFLOC_SCALE_DISTRACTORS="name:points:images ..." replaces them (e.g. a small smoke test).
read -ra distractors <<< "${CPFLOC_SCALE_DISTRACTORS:-d0.2m:200000:640 d1.8m:1800000:5760 d3m:3000000:9600}"

synth_distractor() {  # dir points images seed_db seed
  local dir=$1 points=$2 images=$3 seed_db=$4 seed=$5
  [ -d "$dir/map" ] && return 0
  rm -rf "$dir"
  log "synth $dir ($points points, $images images, descriptors from $seed_db)"
  /usr/bin/time -f "wall %e s, peak RSS %M KiB" "${heavy[@]}" "$cpfloc" -q synth --out "$dir" \
    --points "$points" --images "$images" --track-length 5 --queries 0 --outlier-fraction 0 \
    --descriptor-source "$seed_db" --seed "$seed" --binary --threads 2 > "$dir.synth.txt" 2>&1
  du -sh "$dir" >> "$dir.synth.txt"
}

build_map() {  # name pair_args...
  local name=$1; shift
  log "build $name"
  /usr/bin/time -f "wall %e s, peak RSS %M KiB" "${heavy[@]}" "$cpfloc" build --threads 2 \
    "$@" --out "$out/$name.cpfm" > "$out/$name.build.txt" 2>&1
  "$cpfloc" inspect "$out/$name.cpfm" > "$out/$name.inspect.txt"
}

run_series() {  # query_scene
  local scene=$1 first others seed_db seed_base
  case $scene in
    castle) first=$castle; others=("$fountain" "$south"); seed_db=$south/map/database.db; seed_base=100 ;;
    south_building) first=$south; others=("$castle" "$fountain"); seed_db=$castle/map/database.db; seed_base=200 ;;
    *) echo "unknown series '$scene' (castle, south_building or all)" >&2; exit 2 ;;
  esac
  local pairs=(--sparse "$first/map" --database "$first/map/database.db")
  local models=() labels=()
  build_map "$scene.alone" "${pairs[@]}"
  models+=("$out/$scene.alone.cpfm"); labels+=("$scene alone")
  for dir in "${others[@]}"; do pairs+=(--sparse "$dir/map" --database "$dir/map/database.db"); done
  build_map "$scene.real" "${pairs[@]}"
  models+=("$out/$scene.real.cpfm"); labels+=("+ other real scenes")
  local k=0
  for d in "${distractors[@]}"; do
    IFS=: read -r dname dpoints dimages <<< "$d"
    local ddir=$out/synth_$scene.$dname
    synth_distractor "$ddir" "$dpoints" "$dimages" "$seed_db" $((seed_base + k))
    pairs+=(--sparse "$ddir/map" --database "$ddir/map/database.db")
    build_map "$scene.$dname" "${pairs[@]}"
    models+=("$out/$scene.$dname.cpfm"); labels+=("+ synth $dname")
    k=$((k + 1))
  done

  local model_args=()
  for i in "${!models[@]}"; do model_args+=(--model "${models[$i]}" --label "${labels[$i]}"); done
  local query_sets=("$scene:$first")
  [ "$scene" = castle ] && query_sets+=("castle_p19:$castle_p19")
  for entry in "${query_sets[@]}"; do
    local qname=${entry%%:*} qdir=${entry#*:}
    log "localize_bench $qname queries in ${#models[@]} maps (not niced: latency)"
    "$bench" "${model_args[@]}" --queries "$qdir/queries/queries_with_intrinsics.txt" \
      --features "$qdir/queries/query_features.db" --reference "$qdir/queries/reference_poses.txt" \
      --focal known,unknown --repeats "$repeats" --json "$out/$qname.scale.json" \
      --plot "$out/$qname.scale" --plot-title "$qname queries" > "$out/$qname.scale.txt"
    sed -n '/^== summary/,$p' "$out/$qname.scale.txt"
  done

  if [ "$keep" != 1 ]; then
    log "removing the synthetic scenes and the two largest models of $scene (numbers kept)"
    for d in "${distractors[@]}"; do
      IFS=: read -r dname _ <<< "$d"
      rm -rf "$out/synth_$scene.$dname"
    done
    # The two largest models (the last two distractor sizes).
    for d in "${distractors[@]: -2}"; do
      IFS=: read -r dname _ <<< "$d"
      rm -f "$out/$scene.$dname.cpfm"
    done
  fi
}

log "disk before: $(df -h --output=avail "$out" | tail -1) free under $out"
case $series in
  all) run_series castle; run_series south_building ;;
  *) run_series "$series" ;;
esac
log "outputs in $out (*.scale.txt tables, *.scale.json, *.scale.{localized,latency}.png)"
