#!/usr/bin/env bash
# Breaking-point curves (docs/BENCHMARKS.md, "Breaking-point curves (issue 10)"): every
# method of configs/hard_benchmark_methods.txt on the same queries in one process (`cpfloc
# methods`), in both focal modes, one knob at a time from easy to failing:
#   synthetic (100k points, 300 images, 100 queries, descriptors seeded from the castle):
#     scene knobs (a scene and a model per value): descriptor noise, repeated-structure fraction
#     (also of identical lookalikes in groups of 16), group size and likeness (scattered over the
#     city; identical lookalikes in groups of 8-32),
#     track length (at descriptor noise 0.11 and 0.14);
#     query knobs (new queries for the base map, `cpfloc synth --queries-only`): outlier keypoint
#     fraction (real descriptors of the fountain scene), keypoints per query (down to 30);
#   south_building (real, 32 queries): keeping a share of the keypoints, adding keypoints with real
#     castle descriptors (to the full query, and to one that kept 6 % of its keypoints).
# Then `cpfloc curves`: one PNG per knob, curves.md (tables), curves.tsv, in $out/curves.
# Not run in CI. Running time at these sizes on the shared 2-core machine: 1 h 23 min (4,978 s,
# 2026-12-25 session 14, integer centroids, beside builds); 1 h 38 min (5,859 s,
# the 11 methods of today's file, 2026-12-25, beside a sanitizer build; 3,319 s for 10 methods
# at load 2-4 the day before; a scene knob value takes 1-4 min, south_building 17 min); the first run, 7 methods under load 2-8, took 1 h 50 min —
# docs/BENCHMARKS.md "Breaking-point curves". Disk: one 260 MB scene at a time. The figures are
# reduced with pngquant when it is installed (apt-get install pngquant).
# Usage: bash scripts/hard_benchmarks.sh [all|synth|south|report] [KNOB ...]  (or focal|crops|before_after)
#   KNOB ...: run only these knobs (e.g. repeated_prototype_noise); their records replace the
#   knob's old ones in $out/records_*.jsonl, the other knobs' records are kept.
#   CPFLOC_VALUES_<KNOB>="v1 v2 ...": sweep only these values of KNOB (e.g. the hard end:
#   CPFLOC_VALUES_query_outlier_fraction="0.993 0.995"); the other knobs keep their full range.
#   CPFLOC_METHODS=FILE: another methods file (configs/paper_deviation_methods.txt: issue 11's
#   deviations from the paper).
#   CPFLOC_BUILD_FLAGS="...": extra `cpfloc build` flags for every model (a build-side A/B, e.g.
#   --integer-centroids; with CPFLOC_HARD_DIR set apart so the default records stay).
#   focal|crops|before_after: the unknown-focal field-of-view curves (scripts/focal_benchmarks.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in
  focal|crops|before_after) exec bash scripts/focal_benchmarks.sh "$@" ;;
esac
what=${1:-all}
shift || true
only=("$@")
build=${CPFLOC_BUILD_DIR:-build}
data=${CPFLOC_DATASETS:-../shared/datasets}
out=${CPFLOC_HARD_DIR:-out/hard_benchmarks}
methods=${CPFLOC_METHODS:-configs/hard_benchmark_methods.txt}
cpfloc="$build/src/tools/cpfloc"
read -r -a build_flags <<< "${CPFLOC_BUILD_FLAGS:-}"
castle_db="$data/strecha_castle_p30/map/database.db"
fountain_db="$data/strecha_fountain_p11/map/database.db"
south="$data/south_building"
mkdir -p "$out"
SECONDS=0
log() { echo "== [$(date +%T), ${SECONDS} s] $*" >&2; }
# The values to sweep of a knob: $CPFLOC_VALUES_<knob> when set, else the defaults given.
knob_values() {  # knob default_values...
  local override="CPFLOC_VALUES_$1"; shift
  if [ -n "${!override:-}" ]; then echo "${!override}"; else echo "$*"; fi
}
wanted() {  # knob: is it in the KNOB filter (or is there none)?
  [ ${#only[@]} -eq 0 ] && return 0
  local k; for k in "${only[@]}"; do [ "$k" = "$1" ] && return 0; done; return 1
}
# Start a records file: empty it, or (with a KNOB filter) drop only the filtered knobs' records.
start_records() {
  if [ ${#only[@]} -eq 0 ]; then rm -f "$1"; return; fi
  [ -f "$1" ] || return 0
  local k pattern=""
  for k in "${only[@]}"; do pattern+="${pattern:+|}\"knob\":\"$k\""; done
  grep -Ev "$pattern" "$1" > "$1.tmp" || true
  mv "$1.tmp" "$1"
}

# The medium synthetic scene every synthetic curve starts from: prototypes from the castle's
# real descriptors, keypoints in no track with the fountain's real descriptors (clutter of
# another scene), 4,000 keypoints per query (half of them in no track) unless a knob says.
synth_size=(--points 100000 --images 300 --queries 100 --descriptor-source "$castle_db"
            --outlier-descriptor-source "$fountain_db" --threads 2)
keypoints() { [ "$1" = --features-per-query ] || echo "--features-per-query 4000"; }

methods_run() {  # records_file, then `cpfloc methods` arguments
  local records=$1; shift
  "$cpfloc" -q methods --methods "$methods" --focal known unknown --stage-analysis \
    --records "$records" "$@" >> "$out/methods.log"
}

# One scene and one model per value of a scene knob (about 260 MB each, deleted after use).
scene_knob() {  # knob flag "fixed synth args" values...
  local knob=$1 flag=$2 fixed=$3; shift 3
  wanted "$knob" || return 0
  # shellcheck disable=SC2046
  set -- $(knob_values "$knob" "$@")
  local dir="$out/scene"
  for value in "$@"; do
    rm -rf "$dir" "$dir.cpfm"
    log "synth: $knob = $value"
    # shellcheck disable=SC2086
    "$cpfloc" -q synth --out "$dir" "${synth_size[@]}" $(keypoints "$flag") $fixed "$flag" "$value" > /dev/null
    "$cpfloc" -q build --sparse "$dir/map" --database "$dir/map/database.db" --out "$dir.cpfm" \
      --threads 2 "${build_flags[@]}" > /dev/null
    methods_run "$out/records_synth.jsonl" --model "$dir.cpfm" --sparse "$dir/map" \
      --database "$dir/map/database.db" --query-dir "$dir/queries" --scene synth \
      --knob "$knob" --values "$value"
    rm -rf "$dir" "$dir.cpfm"
  done
}

# New query sets for the base map, all localized in one process (one model, one baseline).
query_knob() {  # knob flag "fixed synth args" values...
  local knob=$1 flag=$2 fixed=$3; shift 3
  wanted "$knob" || return 0
  # shellcheck disable=SC2046
  set -- $(knob_values "$knob" "$@")
  local dirs=()
  for value in "$@"; do
    local dir="$out/queries_${knob}_$value"
    rm -rf "$dir"
    # shellcheck disable=SC2086
    "$cpfloc" -q synth --out "$dir" "${synth_size[@]}" $(keypoints "$flag") $fixed "$flag" "$value" \
      --queries-only > /dev/null
    dirs+=(--query-dir "$dir/queries")
  done
  log "synth: $knob = $*"
  methods_run "$out/records_synth.jsonl" --model "$out/base.cpfm" --sparse "$out/base/map" \
    --database "$out/base/map/database.db" "${dirs[@]}" --scene synth --knob "$knob" --values "$@"
  for value in "$@"; do rm -rf "$out/queries_${knob}_$value"; done
}

if [ "$what" = all ] || [ "$what" = synth ]; then
  start_records "$out/records_synth.jsonl"
  if wanted query_outlier_fraction || wanted features_per_query; then
    rm -rf "$out/base" "$out/base.cpfm"
    log "synth: base scene"
    "$cpfloc" -q synth --out "$out/base" "${synth_size[@]}" $(keypoints none) > /dev/null
    "$cpfloc" -q build --sparse "$out/base/map" --database "$out/base/map/database.db" \
      --out "$out/base.cpfm" --threads 2 "${build_flags[@]}" > /dev/null
  fi
  query_knob query_outlier_fraction --query-outlier-fraction "" \
    0.5 0.9 0.97 0.99 0.993 0.995 0.997 0.998
  query_knob features_per_query --features-per-query "" 4000 1000 300 120 80 60 40 30
  rm -rf "$out/base" "$out/base.cpfm"
  scene_knob descriptor_noise --descriptor-noise "" 0.014 0.04 0.07 0.09 0.1 0.11 0.12 0.13 0.14 0.16
  scene_knob repeated_structure_fraction --repeated-fraction "--repeated-layout scattered" \
    0 0.5 0.8 0.9 0.95 1
  scene_knob repeated_group_size --repeated-group-size \
    "--repeated-layout scattered --repeated-fraction 1" 2 4 8 16 32
  # How alike a group's members are (0: identical lookalikes scattered over the city).
  scene_knob repeated_prototype_noise --repeated-prototype-noise \
    "--repeated-layout scattered --repeated-fraction 1 --repeated-group-size 8" 0.006 0.003 0.0015 0
  # Identical lookalikes in ever larger groups: every member of a group matches every query
  # descriptor of any member, so the candidates per descriptor grow with the group.
  scene_knob repeated_group_size_identical --repeated-group-size \
    "--repeated-layout scattered --repeated-fraction 1 --repeated-prototype-noise 0" 8 12 16 24 32
  # The repeated fraction where lookalikes break the methods (identical, in groups of 16, where
  # the group-size sweep takes CPF below 50 %): at the default prototype noise no fraction does.
  scene_knob repeated_structure_fraction_identical --repeated-fraction \
    "--repeated-layout scattered --repeated-group-size 16 --repeated-prototype-noise 0" 0 0.9 0.95 0.98 0.99 0.995 1
  # At the default noise no track length breaks anything; near CPF's breaking noise it shows
  # what longer tracks buy.
  scene_knob mean_track_length --track-length "--descriptor-noise 0.11" 2 3 5 8
  # The same near the baseline's breaking noise (0.14): where short tracks break the baseline.
  scene_knob mean_track_length_noise014 --track-length "--descriptor-noise 0.14" 2 3 5 8
  log "synth: done"
fi

if [ "$what" = all ] || [ "$what" = south ]; then
  start_records "$out/records_south.jsonl"
  log "south_building: model"
  "$cpfloc" -q build --sparse "$south/map" --database "$south/map/database.db" \
    --out "$out/south_building.cpfm" "${build_flags[@]}" > /dev/null
  common=(--model "$out/south_building.cpfm" --sparse "$south/map" --database "$south/map/database.db"
          --query-dir "$south/queries" --scene south_building)
  if wanted keep_fraction; then
    log "south_building: keep_fraction"
    # shellcheck disable=SC2046
    methods_run "$out/records_south.jsonl" "${common[@]}" --knob keep_fraction \
      --degrade keep_fraction --values $(knob_values keep_fraction 1 0.5 0.25 0.12 0.06 0.03 0.015 0.008)
  fi
  # 23 is the most the request limit allows (max_features 100,000; the largest south_building
  # query has 4,051 keypoints, x 24 = 97,224).
  if wanted added_per_keypoint; then
    log "south_building: added_per_keypoint (castle descriptors)"
    # shellcheck disable=SC2046
    methods_run "$out/records_south.jsonl" "${common[@]}" --knob added_per_keypoint \
      --degrade added_per_keypoint --distractors "$castle_db" \
      --values $(knob_values added_per_keypoint 0 1 2 4 8 16 23)
  fi
  # The same on a query that kept 6 % of its keypoints (about 200): distractors alone never break
  # the full query (23 per keypoint is 96 % clutter), a sparse one reaches 99.7 %.
  if wanted added_per_keypoint_keep6; then
    log "south_building: added_per_keypoint_keep6 (castle descriptors, 6 % of the keypoints kept)"
    # shellcheck disable=SC2046
    methods_run "$out/records_south.jsonl" "${common[@]}" --knob added_per_keypoint_keep6 \
      --keep-fraction 0.06 --degrade added_per_keypoint --distractors "$castle_db" \
      --values $(knob_values added_per_keypoint_keep6 0 1 2 4 8 16 23)
  fi
  log "south_building: done"
fi

records=()
for f in "$out"/records_synth.jsonl "$out"/records_south.jsonl; do
  [ -f "$f" ] && records+=(--records "$f")
done
"$cpfloc" -q curves "${records[@]}" --out-dir "$out/curves" > /dev/null
# The figures in docs/images are these PNGs reduced to a palette (about a third of the bytes).
if command -v pngquant > /dev/null; then
  pngquant --quality 60-90 --speed 1 --strip --force --ext .png "$out"/curves/*.png
fi
log "curves, tables and TSV in $out/curves (total ${SECONDS} s)"
