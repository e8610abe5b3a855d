#!/usr/bin/env bash
# Server benchmarks of docs/BENCHMARKS.md, "Server": throughput with 1 vs 2 workers (closed
# loop, 2 requests in flight), the sequential round trip vs the in-process latency, both for
# unary Localize and for LocalizeStream, the same figures for the transport floor
# (bench/server/transport_bench --serve: a gRPC server process that only stays busy for the
# in-process median, driven by the same cpfloc-client), and RSS with 1 and 3 models loaded. Each round runs everything once, interleaved; the summary
# gives the median over rounds of every figure and of every ratio (this machine is shared).
# Loopback only; every run stops by itself.
# Usage: bash scripts/bench_server.sh [SECONDS_PER_RUN] [ROUNDS]   (needs scripts/build.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-8}
rounds=${2:-3}
source scripts/castle_bench_env.sh
transport=("$build/bench/server/transport_bench" "${queries[@]}")

start_server() {  # port_file args...
  local port_file=$1; shift
  rm -f "$port_file"
  "$build/server/cpfloc-server" --listen 127.0.0.1:0 --port-file "$port_file" "$@" \
    > "$port_file.log" 2>&1 &
  server_pid=$!
  for _ in $(seq 1 300); do [ -s "$port_file" ] && break; sleep 0.1; done
  address=$(head -1 "$port_file")
}
start_floor() {  # workers work_ms: the transport floor as a server process of its own
  rm -f "$out/floor.port"
  "${transport[@]}" --serve "$out/floor.port" --workers "$1" --work-ms "$2" > "$out/floor.log" 2>&1 &
  server_pid=$!
  for _ in $(seq 1 300); do [ -s "$out/floor.port" ] && break; sleep 0.1; done
  address=$(head -1 "$out/floor.port")
}
stop_server() { kill -TERM "$server_pid"; wait "$server_pid" || true; }
rss_kib() { awk '/VmRSS/ {print $2}' "/proc/$1/status"; }
load() {  # server(cpfloc|floor) name workers concurrency [--stream]
  local kind=$1 name=$2 workers=$3 concurrency=$4; shift 4
  if [ "$kind" = cpfloc ]; then
    start_server "$out/server.port" --model castle="$model" --workers "$workers"
  else
    start_floor "$workers" "$inprocess_ms"
  fi
  "$build/client/cpfloc-client" --quiet load --server "$address" --model castle "${queries[@]}" "$@" \
    --concurrency "$concurrency" --max --duration "$seconds" --json > "$out/server.$kind.$name.r$round.json"
  if [ "$kind.$name" = cpfloc.unary_sequential ]; then
    echo "$(rss_kib "$server_pid")" > "$out/server.rss_one.r$round.txt"
  fi
  stop_server
}

for round in $(seq 1 "$rounds"); do
  echo "bench_server: round $round / $rounds" >&2
  "$build/bench/pipeline/localize_bench" --model "$model" "${queries[@]}" --repeats 20 \
    > "$out/server.inprocess.r$round.txt"
  # The in-process median of the default configuration (the last "total" figure).
  inprocess_ms=$(awk '$1 == "total" && $2 ~ /^[0-9.]+$/ {t = $2} END {print t}' "$out/server.inprocess.r$round.txt")
  echo "$inprocess_ms" > "$out/server.inprocess_ms.r$round.txt"
  for kind in cpfloc floor; do
    load "$kind" unary_sequential 1 1
    load "$kind" unary_workers1 1 2
    load "$kind" unary_workers2 2 2
    load "$kind" stream_sequential 1 1 --stream
    load "$kind" stream_workers1 1 2 --stream
    load "$kind" stream_workers2 2 2 --stream
  done
done

cp "$model" "$out/castle_b.cpfm"; cp "$model" "$out/castle_c.cpfm"
start_server "$out/server.port" --model castle="$model" --model b="$out/castle_b.cpfm" \
  --model c="$out/castle_c.cpfm" --workers 1
"$build/client/cpfloc-client" --quiet load --server "$address" --model castle b c "${queries[@]}" \
  --concurrency 1 --max --duration 3 --json > /dev/null
rss_three=$(rss_kib "$server_pid")
stop_server

python3 - "$out" "$rounds" "$rss_three" "$(stat -c %s "$model")" <<'PY'
import json, statistics, sys
out, rounds, rss_three, model_bytes = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
rows = {}  # figure -> values over rounds
def add(key, value): rows.setdefault(key, []).append(value)
for r in range(1, rounds + 1):
    inprocess = float(open(f"{out}/server.inprocess_ms.r{r}.txt").read())
    add("in-process median ms", inprocess)
    for kind in ("cpfloc", "floor"):
        for rpc in ("unary", "stream"):
            runs = {n: json.load(open(f"{out}/server.{kind}.{rpc}_{n}.r{r}.json"))
                    for n in ("sequential", "workers1", "workers2")}
            seq = runs["sequential"]["latency_ms"]["p50"]
            tag = f"{kind} {rpc}:"
            add(f"{tag} sequential p50 ms", seq)
            add(f"{tag} round trip - in-process ms", seq - inprocess)
            add(f"{tag} round trip - in-process %", 100 * (seq - inprocess) / inprocess)
            add(f"{tag} 1 worker req/s", runs["workers1"]["throughput_rps"])
            add(f"{tag} 2 workers req/s", runs["workers2"]["throughput_rps"])
            add(f"{tag} 2 workers / 1 worker", runs["workers2"]["throughput_rps"] / runs["workers1"]["throughput_rps"])
            add(f"{tag} errors", sum(run["errors"] for run in runs.values()))
    add("RSS one model KiB (after load)", int(open(f"{out}/server.rss_one.r{r}.txt").read()))
print(f"{'figure':44s} {'median':>9s}   rounds")
for key, values in rows.items():
    print(f"{key:44s} {statistics.median(values):9.2f}   " + " ".join(f"{v:.2f}" for v in values))
print(f"{'RSS three models KiB (after load)':44s} {rss_three:9d}")
print(f"{'model file bytes':44s} {model_bytes:9d}")
PY
