#!/usr/bin/env bash
# Server benchmarks of docs/BENCHMARKS.md: throughput with 1 vs 2 workers (closed loop, 2
# requests in flight), client round trip vs server compute vs in-process latency, and RSS with
# 1 and 3 models loaded. Loopback only; every run stops by itself.
# Usage: bash scripts/bench_server.sh [SECONDS]    (needs a built tree: scripts/build.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-10}
build=${CPFLOC_BUILD_DIR:-build}
data=${CPFLOC_DATASETS:-../shared/datasets}
out=${CPFLOC_BENCH_DIR:-out/benchmarks}
mkdir -p "$out"
castle="$data/strecha_castle_p30"
model="$out/castle.cpfm"
[ -f "$model" ] || "$build/src/tools/cpfloc" -q build --sparse "$castle/map" \
  --database "$castle/map/database.db" --out "$model" > /dev/null
queries=(--queries "$castle/queries/queries_with_intrinsics.txt" --features "$castle/queries/query_features.db")

start_server() {  # port_file args...
  local port_file=$1; shift
  rm -f "$port_file"
  "$build/server/cpfloc-server" --listen 127.0.0.1:0 --port-file "$port_file" "$@" \
    > "$port_file.log" 2>&1 &
  server_pid=$!
  for _ in $(seq 1 300); do [ -s "$port_file" ] && break; sleep 0.1; done
  address=$(head -1 "$port_file")
}
stop_server() { kill -TERM "$server_pid"; wait "$server_pid" || true; }
rss_kib() { awk '/VmRSS/ {print $2}' "/proc/$1/status"; }

for workers in 1 2; do
  start_server "$out/server.port" --model castle="$model" --workers "$workers"
  "$build/client/cpfloc-client" load --server "$address" --model castle "${queries[@]}" \
    --concurrency 2 --max --duration "$seconds" --json > "$out/server.load.workers$workers.json"
  stop_server
done
start_server "$out/server.port" --model castle="$model" --workers 1
"$build/client/cpfloc-client" load --server "$address" --model castle "${queries[@]}" \
  --concurrency 1 --max --duration "$seconds" --json > "$out/server.load.sequential.json"
echo "rss_one_model_kib $(rss_kib "$server_pid")" > "$out/server.rss.txt"
stop_server
cp "$model" "$out/castle_b.cpfm"; cp "$model" "$out/castle_c.cpfm"
start_server "$out/server.port" --model castle="$model" --model b="$out/castle_b.cpfm" \
  --model c="$out/castle_c.cpfm" --workers 1
"$build/client/cpfloc-client" load --server "$address" --model castle b c "${queries[@]}" \
  --concurrency 1 --max --duration 3 --json > /dev/null
echo "rss_three_models_kib $(rss_kib "$server_pid")" >> "$out/server.rss.txt"
echo "model_file_bytes $(stat -c %s "$model")" >> "$out/server.rss.txt"
stop_server
"$build/bench/pipeline/localize_bench" --model "$model" "${queries[@]}" --repeats 20 \
  > "$out/server.inprocess.txt"
for f in "$out"/server.load.*.json; do
  python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(sys.argv[1], {k: r[k] for k in r if not isinstance(r[k], (dict, list))})" "$f"
done
cat "$out/server.rss.txt"
grep -E "total" "$out/server.inprocess.txt"
