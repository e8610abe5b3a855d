#!/usr/bin/env bash
# What the heap trimmer costs on the request path (docs/BENCHMARKS.md, "Server"): the same castle
# load against servers with heap_trim_interval_seconds 0 ("off": glibc's arenas, never trimmed;
# the behaviour before), 10 (the default) and 1 (ten times as often: the cost made visible).
# Closed loop: sequential (1 worker, 1 in flight: round trip p50 / p99) and 2 workers with 2 in
# flight (throughput, then the server's RSS). Runs are longer than the default interval, so each
# sees trims. Each round runs every setting once, interleaved; the summary gives medians over
# rounds and the ratios to "off". Loopback only; every run stops by itself.
# Usage: bash scripts/bench_heap_trim.sh [SECONDS_PER_RUN] [ROUNDS]   (needs scripts/build.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-12}
rounds=${2:-3}
source scripts/castle_bench_env.sh

run() {  # interval name workers concurrency
  local interval=$1 name=$2 workers=$3 concurrency=$4
  rm -f "$out/trim.port"
  "$build/server/cpfloc-server" --listen 127.0.0.1:0 --port-file "$out/trim.port" --model castle="$model" \
    --workers "$workers" --heap-trim-interval-seconds "$interval" > "$out/trim.server.log" 2>&1 &
  local pid=$!
  for _ in $(seq 1 300); do [ -s "$out/trim.port" ] && break; sleep 0.1; done
  "$build/client/cpfloc-client" --quiet load --server "$(head -1 "$out/trim.port")" --model castle \
    "${queries[@]}" --concurrency "$concurrency" --max --duration "$seconds" --json \
    > "$out/trim.$interval.$name.r$round.json"
  awk '/VmRSS/ {print $2}' "/proc/$pid/status" > "$out/trim.$interval.$name.r$round.rss_kb"
  kill -TERM "$pid"; wait "$pid" || true
}

for round in $(seq 1 "$rounds"); do
  echo "bench_heap_trim: round $round / $rounds (load average $(cut -d' ' -f1-3 /proc/loadavg))" >&2
  for interval in 0 10 1; do
    run "$interval" sequential 1 1
    run "$interval" workers2 2 2
  done
done

python3 - "$out" "$rounds" <<'PY'
import json, statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
def figure(interval, name, key):
    values = []
    for r in range(1, rounds + 1):
        base = "%s/trim.%s.%s.r%d" % (out, interval, name, r)
        if key == "rss":
            values.append(int(open(base + ".rss_kb").read()) / 1024.0)
            continue
        report = json.load(open(base + ".json"))
        if report["errors"]:
            sys.exit("interval %s %s round %d: %d errors" % (interval, name, r, report["errors"]))
        values.append(report["throughput_rps"] if key == "rps" else report["latency_ms"][key])
    return values
print("| figure | off (0) | default (10 s) | 1 s | 10 s / off | 1 s / off |")
print("|---|---|---|---|---|---|")
for name, key, label in (("sequential", "p50", "sequential round trip p50 ms"),
                         ("sequential", "p99", "sequential round trip p99 ms"),
                         ("workers2", "rps", "2 workers, 2 in flight, req/s"),
                         ("workers2", "rss", "RSS after the 2-worker run, MB")):
    off, ten, one = (figure(i, name, key) for i in ("0", "10", "1"))
    cells = ["%.2f (%s)" % (statistics.median(v), " ".join("%.2f" % x for x in v)) for v in (off, ten, one)]
    ratios = ["%.3f" % statistics.median([b / a for a, b in zip(off, v)]) for v in (ten, one)]
    print("| %s | %s | %s |" % (label, " | ".join(cells), " | ".join(ratios)))
PY
