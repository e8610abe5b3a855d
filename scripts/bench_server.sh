#!/usr/bin/env bash
# Server benchmarks of docs/BENCHMARKS.md: throughput with 1 vs 2 workers (closed loop, 2
# requests in flight), client round trip vs in-process latency, the same figures for the
# transport floor (bench/server/transport_bench: a gRPC server that only stays busy for the
# in-process median), and RSS with 1 and 3 models loaded. Loopback only; every run stops by
# itself.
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

# Unary calls, then the same on LocalizeStream (one stream per client slot).
for rpc in unary stream; do
  flag=(); suffix=""
  if [ "$rpc" = stream ]; then flag=(--stream); suffix=".stream"; fi
  for workers in 1 2; do
    start_server "$out/server.port" --model castle="$model" --workers "$workers"
    "$build/client/cpfloc-client" load --server "$address" --model castle "${queries[@]}" "${flag[@]}" \
      --concurrency 2 --max --duration "$seconds" --json > "$out/server.load.workers$workers$suffix.json"
    stop_server
  done
  start_server "$out/server.port" --model castle="$model" --workers 1
  "$build/client/cpfloc-client" load --server "$address" --model castle "${queries[@]}" "${flag[@]}" \
    --concurrency 1 --max --duration "$seconds" --json > "$out/server.load.sequential$suffix.json"
  if [ "$rpc" = unary ]; then echo "rss_one_model_kib $(rss_kib "$server_pid")" > "$out/server.rss.txt"; fi
  stop_server
done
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
# The in-process median of the default configuration (the second "total" line).
inprocess_ms=$(awk '$1 == "total" && $2 ~ /^[0-9.]+$/ {t = $2} END {print t}' "$out/server.inprocess.txt")

# The transport floor: an in-process gRPC server that only keeps a core busy for the same time.
transport=("$build/bench/server/transport_bench" --queries "$castle/queries/queries_with_intrinsics.txt"
           --features "$castle/queries/query_features.db" --work-ms "$inprocess_ms")
calls=$((seconds * 100))
{
  "${transport[@]}" --calls "$calls"
  "${transport[@]}" --calls "$calls" --concurrency 2 --workers 1
  "${transport[@]}" --calls "$calls" --concurrency 2 --workers 2
} > "$out/server.transport.txt"

python3 - "$out" "$inprocess_ms" <<'PY'
import json, re, sys
out, inprocess = sys.argv[1], float(sys.argv[2])
load = {n + s: json.load(open(f"{out}/server.load.{n}{s}.json"))
        for s in ("", ".stream") for n in ("sequential", "workers1", "workers2")}
floor = [dict(re.findall(r"(\w+)=(\S+)", l)) | {
    "p50": float(re.search(r"median ([\d.]+)", l).group(1)),
    "rps": float(re.search(r"([\d.]+) calls/s", l).group(1))} for l in open(f"{out}/server.transport.txt")]
for name, r in load.items():
    lat = r["latency_ms"]
    print(f"cpfloc-server {name:17s} {r['throughput_rps']:6.1f} req/s  p50 {lat['p50']:.2f}  p90 {lat['p90']:.2f}  p99 {lat['p99']:.2f} ms")
for f in floor:
    print(f"floor workers={f['workers']} concurrency={f['concurrency']}  {f['rps']:6.1f} calls/s  p50 {f['p50']:.2f} ms")
print(f"in-process median {inprocess:.2f} ms")
for s in ("", ".stream"):
    seq = load["sequential" + s]["latency_ms"]["p50"]
    kind = "stream" if s else "unary "
    print(f"{kind} round trip - in-process: {seq - inprocess:+.2f} ms = {100 * (seq - inprocess) / inprocess:.1f} %"
          f"   throughput 2 workers / 1 worker: "
          f"{load['workers2' + s]['throughput_rps'] / load['workers1' + s]['throughput_rps']:.2f}x")
print(f"floor  round trip - in-process: {floor[0]['p50'] - inprocess:+.2f} ms = "
      f"{100 * (floor[0]['p50'] - inprocess) / inprocess:.1f} %   throughput 2 workers / 1 worker: "
      f"{floor[2]['rps'] / floor[1]['rps']:.2f}x")
PY
cat "$out/server.rss.txt"
