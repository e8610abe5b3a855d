# Sourced by the castle server benchmarks (bench_server.sh, bench_auth.sh) from the repository
# root: the build, data and output folders (CPFLOC_BUILD_DIR, CPFLOC_DATASETS,
# CPFLOC_BENCH_DIR), the castle model (built once into the output folder) and its queries.
build=${CPFLOC_BUILD_DIR:-build}
data=${CPFLOC_DATASETS:-../shared/datasets}
out=${CPFLOC_BENCH_DIR:-out/benchmarks}
mkdir -p "$out"
castle="$data/strecha_castle_p30"
model="$out/castle.cpfm"
[ -f "$model" ] || "$build/src/tools/cpfloc" -q build --sparse "$castle/map" \
  --database "$castle/map/database.db" --out "$model" > /dev/null
queries=(--queries "$castle/queries/queries_with_intrinsics.txt" --features "$castle/queries/query_features.db")
