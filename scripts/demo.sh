#!/usr/bin/env bash
# The main job, end to end on built-in data: installs what is missing, builds, generates a
# synthetic COLMAP reconstruction + database + queries, builds the compact model from it,
# inspects it and localizes the queries.
# Usage: bash scripts/demo.sh [COLMAP_DATASET_DIR]   (e.g. ../shared/datasets/strecha_castle_p30)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
build_dir=${CPFLOC_BUILD_DIR:-build}
cpfloc="$build_dir/src/tools/cpfloc"
work=${CPFLOC_DEMO_DIR:-out/demo}
mkdir -p "$work"

if [ $# -ge 1 ]; then
  dataset=$1
else
  dataset="$work/synthetic"
  if [ ! -d "$dataset/map" ]; then
    rm -rf "$dataset"
    "$cpfloc" synth --out "$dataset"
  fi
fi

model="$work/$(basename "$dataset").cpfm"
"$cpfloc" build --sparse "$dataset/map" --database "$dataset/map/database.db" --out "$model"
"$cpfloc" inspect "$model"
if "$cpfloc" localize --help >/dev/null 2>&1; then
  "$cpfloc" localize --model "$model" --queries "$dataset/queries/queries_with_intrinsics.txt" \
    --features "$dataset/queries/query_features.db" --out "$work/results.txt" \
    --diagnostics "$work/diagnostics.jsonl"
  if "$cpfloc" eval --help >/dev/null 2>&1; then
    "$cpfloc" eval --results "$work/results.txt" --reference "$dataset/queries/reference_poses.txt" --model "$model"
  fi
fi
