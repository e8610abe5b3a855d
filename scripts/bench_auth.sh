#!/usr/bin/env bash
# What authentication costs on the request path (docs/BENCHMARKS.md, "Server security"): the
# same castle load against a server without credentials ("open") and one with a tokens file,
# every call carrying a bearer token, and the per-client in-flight cap on ("auth": SHA-256 of
# the token, constant-time comparison, cap bookkeeping). Closed loop: sequential (1 worker, 1 in
# flight: round trip p50) and 2 workers with 2 in flight (throughput). Each round runs every
# setting once, interleaved; the summary gives medians over rounds and the auth/open ratios.
# Loopback only; every run stops by itself.
# Usage: bash scripts/bench_auth.sh [SECONDS_PER_RUN] [ROUNDS]   (needs scripts/build.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-5}
rounds=${2:-3}
source scripts/castle_bench_env.sh
token=$(head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n')
printf '%s\n' "$token" > "$out/auth.token"
printf 'bench localize sha256:%s\n' "$(printf %s "$token" | sha256sum | cut -d' ' -f1)" > "$out/auth.tokens"
chmod 600 "$out/auth.token" "$out/auth.tokens"

run() {  # setting(open|auth) name workers concurrency
  local setting=$1 name=$2 workers=$3 concurrency=$4 server_args=() client_args=()
  if [ "$setting" = auth ]; then
    server_args=(--auth-tokens "$out/auth.tokens" --max-in-flight-per-client 8)
    client_args=(--token-file "$out/auth.token")
  fi
  rm -f "$out/auth.port"
  "$build/server/cpfloc-server" --listen 127.0.0.1:0 --port-file "$out/auth.port" --model castle="$model" \
    --workers "$workers" "${server_args[@]}" > "$out/auth.server.log" 2>&1 &
  local pid=$!
  for _ in $(seq 1 300); do [ -s "$out/auth.port" ] && break; sleep 0.1; done
  "$build/client/cpfloc-client" --quiet load --server "$(head -1 "$out/auth.port")" --model castle \
    "${queries[@]}" "${client_args[@]}" --concurrency "$concurrency" --max --duration "$seconds" --json \
    > "$out/auth.$setting.$name.r$round.json"
  kill -TERM "$pid"; wait "$pid" || true
}

for round in $(seq 1 "$rounds"); do
  echo "bench_auth: round $round / $rounds" >&2
  for setting in open auth; do
    run "$setting" sequential 1 1
    run "$setting" workers2 2 2
  done
done

python3 - "$out" "$rounds" <<'PY'
import json, statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
def figure(setting, name, key):
    values = []
    for r in range(1, rounds + 1):
        report = json.load(open("%s/auth.%s.%s.r%d.json" % (out, setting, name, r)))
        if report["errors"]:
            sys.exit("%s %s round %d: %d errors" % (setting, name, r, report["errors"]))
        values.append(report["latency_ms"]["p50"] if key == "p50" else report["throughput_rps"])
    return values
print("| figure | open | auth | auth / open |")
print("|---|---|---|---|")
for name, key, unit in (("sequential", "p50", "ms"), ("workers2", "rps", "req/s")):
    a, b = figure("open", name, key), figure("auth", name, key)
    ratios = [y / x for x, y in zip(a, b)]
    print("| %s %s | %.2f %s (%s) | %.2f %s (%s) | %.3f (%s) |" % (
        name, "round trip p50" if key == "p50" else "throughput", statistics.median(a), unit,
        " ".join("%.2f" % v for v in a), statistics.median(b), unit, " ".join("%.2f" % v for v in b),
        statistics.median(ratios), " ".join("%.3f" % v for v in ratios)))
PY
