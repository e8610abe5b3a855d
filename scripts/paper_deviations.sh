#!/usr/bin/env bash
# "Deviations from the paper, measured" (docs/BENCHMARKS.md): `cpfloc deviations` on every shared
# real set, both focal modes, one process per set (each variant on the same queries).
#   bash scripts/paper_deviations.sh [out_dir]      -> out_dir/NAME.deviations.txt (default out/deviations)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
data=${CPFLOC_DATASETS:-$root/../shared/datasets}
out=${1:-$root/out/deviations}
cpfloc=$root/build/src/tools/cpfloc
mkdir -p "$out"

model() {  # name map_dir
  [ -f "$out/$1.cpfm" ] || "$cpfloc" -q build --sparse "$2" --database "$2/database.db" --out "$out/$1.cpfm"
}
run() {  # name model queries_dir
  local queries=$3
  "$cpfloc" -q deviations --model "$out/$2.cpfm" --queries "$queries/queries_with_intrinsics.txt" \
    --features "$queries/query_features.db" --reference "$queries/reference_poses.txt" \
    --focal both --out-dir "$out/$1" | tee "$out/$1.deviations.txt"
}

model castle "$data/strecha_castle_p30/map"
model fountain "$data/strecha_fountain_p11/map"
model south_building "$data/south_building/map"
run castle castle "$data/strecha_castle_p30/queries"
run castle_p19 castle "$data/strecha_castle_p19_on_p30/queries"
run fountain fountain "$data/strecha_fountain_p11/queries"
run south_building south_building "$data/south_building/queries"
