#!/usr/bin/env bash
# Vocabulary density on the real sets (docs/BENCHMARKS.md, "Vocabulary density"): for each
# `cpfloc build --descriptors-per-word` value, a model per map (castle-P30, fountain-P11,
# south_building; castle-P19's queries use the castle model) and `cpfloc methods` with the
# methods of configs/density_methods.txt in both focal modes on the set's own queries. Records
# (localized share, (0.25 m, 2 deg) share, error quartiles, median ms, model bytes per method) go
# to $out/records.jsonl; `cpfloc curves` draws localized share against the density per set and
# writes $out/curves/curves.md and density_table.py its table to $out/density_table.md. Not run in
# CI: 46 s for 50 100 200 on the shared 2-core machine (2026-12-25), 2.7 min with the seed file.
# Usage: bash scripts/density_sweep.sh [DENSITY ...]   (default 50 100 200)
#   CPFLOC_BUILD_FLAGS="...": extra build flags for every model (e.g. --integer-centroids).
#   CPFLOC_METHODS=FILE: other methods (configs/density_seed_methods.txt: six RANSAC seeds of the
#   default and of the paper preset, for differences of a query or two).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${CPFLOC_BUILD_DIR:-build}
data=${CPFLOC_DATASETS:-../shared/datasets}
out=${CPFLOC_DENSITY_DIR:-out/density}
cpfloc="$build/src/tools/cpfloc"
methods=${CPFLOC_METHODS:-configs/density_methods.txt}
read -r -a build_flags <<< "${CPFLOC_BUILD_FLAGS:-}"
densities=("$@")
[ ${#densities[@]} -gt 0 ] || densities=(50 100 200)
mkdir -p "$out"
rm -f "$out/records.jsonl"
SECONDS=0
log() { echo "== [$(date +%T), ${SECONDS} s] $*" >&2; }

# map_name map_dir query_set...: each query set is a folder under $data with queries/.
sweep_map() {
  local name=$1 map=$2; shift 2
  local density set
  for density in "${densities[@]}"; do
    log "$name: model at $density descriptors per word"
    "$cpfloc" -q build --sparse "$map" --database "$map/database.db" --out "$out/$name.cpfm" \
      --descriptors-per-word "$density" --threads 2 "${build_flags[@]}" > /dev/null
    for set in "$@"; do
      log "$set: methods at $density"
      "$cpfloc" -q methods --methods "$methods" --focal known unknown \
        --model "$out/$name.cpfm" --sparse "$map" --database "$map/database.db" \
        --query-dir "$data/$set/queries" --scene "$set" --knob descriptors_per_word \
        --values "$density" --records "$out/records.jsonl" >> "$out/methods.log"
    done
  done
  rm -f "$out/$name.cpfm"
}

sweep_map castle "$data/strecha_castle_p30/map" strecha_castle_p30 strecha_castle_p19_on_p30
sweep_map fountain "$data/strecha_fountain_p11/map" strecha_fountain_p11
sweep_map south_building "$data/south_building/map" south_building
"$cpfloc" -q curves --records "$out/records.jsonl" --out-dir "$out/curves"
python3 scripts/density_table.py "$out/records.jsonl" > "$out/density_table.md"
log "done: $out/curves/curves.md, $out/density_table.md"
