#!/usr/bin/env bash
# Soak: MINUTES of saturating load on a cpfloc-server on loopback, with storms mixed in:
#   scripts/soak.sh MINUTES
# Every minute, for 60 s and all at once: closed-loop unary load (4 slots) and LocalizeStream
# load (2 slots) on model "castle" (2 workers: always busy), ReloadModel of "castle" every 2 s,
# unload / load / reload cycles of a second model "churn", a SIGHUP every 0.5 s, and bad requests
# (garbage bytes, bad fields, absurd distortion, unknown models; unary and as stream frames) at
# 5 per second. Reported per minute: requests by status, p50 / p99 of both loads, the server's
# RSS (sampled after the minute's load, once every configured model is ready with one mapping
# each) and its anonymous / file-backed parts, the heap gauge (mallinfo2: bytes in use vs. freed bytes the allocator retains) and the
# heap trimmer's trims so far (heap_trim_interval_seconds);
# then the verdict: unexpected failures (any error of the two loads, any bad request not
# answered with its expected status) must be 0 and the RSS growth after minute 2 at most 5 %.
# Output: out/soak/report.md and out/soak/minute-*/ (the raw JSON; CPFLOC_SOAK_OUT=DIR elsewhere).
# The clients and the server run niced (nice -n 10); run the script itself at normal priority.
# Environment: CPFLOC_BUILD_DIR (build), CPFLOC_DATASETS (../shared/datasets),
#   CPFLOC_SOAK_SERVER_FLAGS (extra server flags, e.g. "--retain-freed-memory-mb 0"),
#   CPFLOC_ADMIN_ADDRESS (ModelAdmin address; default: line 3 of the port file, the admin
#   listener the script starts on 127.0.0.1:0 — ModelAdmin is not served on the public port).
set -euo pipefail
cd "$(dirname "$0")/.."
minutes=${1:?usage: scripts/soak.sh MINUTES}
build=${CPFLOC_BUILD_DIR:-build}
datasets=${CPFLOC_DATASETS:-$(cd .. && pwd)/shared/datasets}
castle="$datasets/strecha_castle_p30"
out=${CPFLOC_SOAK_OUT:-out/soak}
rm -rf "$out"
mkdir -p "$out"
out=$(cd "$out" && pwd)  # ModelAdmin takes absolute paths only (the server's cwd is not ours)
for binary in "$build/src/tools/cpfloc" "$build/server/cpfloc-server" "$build/client/cpfloc-client"; do
  [ -x "$binary" ] || { echo "soak.sh: $binary is missing; build first (scripts/build.sh)" >&2; exit 1; }
done
model=$out/castle.cpfm
nice -n 10 "$build/src/tools/cpfloc" -q build --sparse "$castle/map" --database "$castle/map/database.db" --out "$model"
cp "$model" "$out/churn.cpfm"

# shellcheck disable=SC2086
nice -n 10 "$build/server/cpfloc-server" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0 \
  --port-file "$out/ports.txt" --workers 2 --queue-limit 64 --model "castle=$model" \
  --model "churn=$out/churn.cpfm" --admin-listen 127.0.0.1:0 --admin-allowed-root "$out" \
  ${CPFLOC_SOAK_SERVER_FLAGS:-} > "$out/server.log" 2>&1 &
server_pid=$!
trap 'kill -TERM $server_pid 2>/dev/null || true' EXIT
for _ in $(seq 1 600); do [ -s "$out/ports.txt" ] && break; sleep 0.1; done
address=$(sed -n 1p "$out/ports.txt")
metrics=$(sed -n 2p "$out/ports.txt")
admin=${CPFLOC_ADMIN_ADDRESS:-$(sed -n 3p "$out/ports.txt")}
admin=${admin:-$address}
echo "soak.sh: server pid $server_pid on $address (admin $admin, metrics $metrics), $minutes minute(s)"

# GET PATH on the server's metrics port: the HTTP status (or "error") on the first line, then the body.
metrics_get() {
  python3 -c 'import sys, urllib.request, urllib.error
try:
    with urllib.request.urlopen("http://" + sys.argv[1] + sys.argv[2], timeout=10) as r:
        status, body = r.status, r.read()
except urllib.error.HTTPError as e:
    status, body = e.code, e.read()
except Exception:
    status, body = "error", b""
sys.stdout.write("%s\n%s" % (status, body.decode(errors="replace")))' "$metrics" "$1"
}
client=(nice -n 10 "$build/client/cpfloc-client")
helper=(nice -n 10 /usr/bin/python3 scripts/reliability_client.py)
common=(load --server "$address" --model castle --queries "$castle/queries/queries_with_intrinsics.txt"
        --features "$castle/queries/query_features.db" --max --duration 60 --json --attempts 4)
for m in $(seq 1 "$minutes"); do
  dir=$out/minute-$m
  mkdir -p "$dir"
  "${client[@]}" "${common[@]}" --concurrency 4 > "$dir/unary.json" 2> "$dir/unary.err" &
  p1=$!
  "${client[@]}" "${common[@]}" --concurrency 2 --stream > "$dir/stream.json" 2> "$dir/stream.err" &
  p2=$!
  "${helper[@]}" churn --admin "$admin" --name castle --path "$model" --actions reload --interval 2 --seconds 58 \
    > "$dir/reload.json" 2> "$dir/reload.err" &
  p3=$!
  "${helper[@]}" churn --admin "$admin" --name churn --path "$out/churn.cpfm" --interval 0.5 --seconds 58 \
    > "$dir/churn.json" 2> "$dir/churn.err" &
  p4=$!
  "${helper[@]}" bad --server "$address" --dataset "$castle" --seconds 58 --rate 5 > "$dir/bad.json" 2> "$dir/bad.err" &
  p5=$!
  sighups=0
  end=$((SECONDS + 58))
  while [ $SECONDS -lt $end ]; do
    kill -HUP "$server_pid"
    sighups=$((sighups + 1))
    sleep 0.5
  done
  echo "$sighups" > "$dir/sighups.txt"
  for p in $p1 $p2 $p3 $p4 $p5; do wait "$p" || true; done
  # Sample in the configured state, so that minutes compare like with like: the churn cycle
  # may have left "churn" unloaded, and a reload may still hold a model's old mapping (each
  # model file is 1.5 MB, ~3 % of the RSS). A SIGHUP re-adds the configured models; then wait
  # for /readyz (every configured model READY) and for exactly one mapping per model file.
  kill -HUP "$server_pid"
  settled=no
  for _ in $(seq 1 100); do
    sleep 0.2
    ready=$(metrics_get /readyz | head -1)
    maps=$(grep -c '\.cpfm$' "/proc/$server_pid/maps" || true)
    if [ "$ready" = 200 ] && [ "$maps" = 2 ]; then settled=yes; break; fi
  done
  echo "$settled $maps" > "$dir/settled.txt"
  grep VmRSS "/proc/$server_pid/status" | awk '{print $2}' > "$dir/rss_kb.txt"
  # Anonymous memory (heap, stacks: where a leak shows) apart from file pages (the mapped models).
  grep -E '^(RssAnon|RssFile):' "/proc/$server_pid/status" | awk '{print $1, $2}' > "$dir/rss_parts_kb.txt"
  # The heap gauge (mallinfo2): in use (a leak grows it) vs. retained by the allocator.
  metrics_get /metrics | tail -n +2 > "$dir/metrics.txt"
  echo "soak.sh: minute $m done (RSS $(cat "$dir/rss_kb.txt") kB)"
done
kill -TERM "$server_pid"
set +e
wait "$server_pid"
exit_code=$?
set -e
trap - EXIT
echo "$exit_code" > "$out/server_exit_code.txt"

python3 - "$out" "$minutes" <<'PY'
import json, os, sys
out, minutes = sys.argv[1], int(sys.argv[2])
def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except Exception as e:  # a missing or broken report is itself a failure
        return {"_error": "%s: %s" % (path, e)}
rows, unexpected, rss, unsettled = [], 0, [], []
def heap(path):  # cpfloc_heap_bytes{state="in_use"|"retained"} from the minute's /metrics
    values = {}
    try:
        with open(path) as f:
            for line in f:
                for state in ("in_use", "retained"):
                    prefix = 'cpfloc_heap_bytes{state="%s"} ' % state
                    if line.startswith(prefix):
                        values[state] = float(line[len(prefix):])
                if line.startswith("cpfloc_heap_trims_total "):  # the heap trimmer (heap_trim_interval_seconds)
                    values["trims"] = float(line.split()[1])
    except OSError:
        pass
    return values
heaps = []
lines = ["| minute | unary req | unary p50 / p99 ms | stream req | stream p50 / p99 ms | load errors | bad (unexpected) | churn | SIGHUPs | RSS MB | anon / file MB | heap in use / retained MB | heap trims |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
for m in range(1, minutes + 1):
    d = os.path.join(out, "minute-%d" % m)
    u, s = load(d + "/unary.json"), load(d + "/stream.json")
    bad, churn, reload = load(d + "/bad.json"), load(d + "/churn.json"), load(d + "/reload.json")
    errors = {}
    for r in (u, s):
        for k, v in r.get("errors_by_status", {}).items():
            errors[k] = errors.get(k, 0) + v
        if "_error" in r:
            errors["report missing"] = errors.get("report missing", 0) + 1
    bad_unexpected = sum(bad.get("unexpected", {}).values()) + (1 if "_error" in bad else 0)
    reload_failed = sum(v for k, v in reload.get("churn", {}).items() if not k.endswith(" OK")) + (1 if "_error" in reload else 0)
    unexpected += sum(errors.values()) + bad_unexpected + reload_failed
    with open(d + "/rss_kb.txt") as f:
        kb = int(f.read().strip() or 0)
    rss.append(kb)
    parts = {}
    try:
        with open(d + "/rss_parts_kb.txt") as f:
            for line in f:
                name, value = line.split()
                parts[name.rstrip(":")] = int(value)
        with open(d + "/settled.txt") as f:
            settled_text = f.read().split()
        if settled_text[0] != "yes":
            unsettled.append(m)
    except (OSError, ValueError, IndexError):
        unsettled.append(m)
    anon_file = "%.1f / %.1f" % (parts.get("RssAnon", 0) / 1024.0, parts.get("RssFile", 0) / 1024.0)
    with open(d + "/sighups.txt") as f:
        sighups = f.read().strip()
    h = heap(d + "/metrics.txt")
    heaps.append(h)
    heap_text = "%.1f / %.1f" % (h["in_use"] / 2**20, h["retained"] / 2**20) if "retained" in h else "n/a"
    churn_text = ", ".join("%s %d" % (k, v) for k, v in sorted(churn.get("churn", {}).items()))
    lat = lambda r: "%.1f / %.1f" % (r.get("latency_ms", {}).get("p50", 0), r.get("latency_ms", {}).get("p99", 0))
    lines.append("| %d | %s | %s | %s | %s | %s | %d (%d) | %s; reloads %s | %s | %.1f | %s | %s | %s |" % (
        m, u.get("requests", "?"), lat(u), s.get("requests", "?"), lat(s),
        json.dumps(errors) if errors else "0", bad.get("bad_requests", 0), bad_unexpected, churn_text,
        sum(reload.get("churn", {}).values()), sighups, kb / 1024.0, anon_file, heap_text, "%d" % h["trims"] if "trims" in h else "n/a"))
growth = None
heap_growth = "n/a"
if minutes >= 3:
    base = rss[1]
    growth = 100.0 * (max(rss[2:]) - base) / base
    if all("in_use" in h and "retained" in h for h in heaps):
        # Reported, not judged: RSS is the bar; the gauge says what any growth is made of.
        in_use = [h["in_use"] for h in heaps]
        retained = [h["retained"] for h in heaps]
        heap_growth = "in use %+.2f %% (max after minute 2 vs. minute 2; last %+.2f %%), retained %.1f -> %.1f MB" % (
            100.0 * (max(in_use[2:]) - in_use[1]) / in_use[1], 100.0 * (in_use[-1] - in_use[1]) / in_use[1],
            retained[1] / 2**20, retained[-1] / 2**20)
with open(os.path.join(out, "server_exit_code.txt")) as f:
    server_exit = f.read().strip()
verdict = ["", "unexpected failures: %d" % unexpected,
           "RSS growth after minute 2: %s" % ("n/a (fewer than 3 minutes)" if growth is None else "%.2f %%" % growth),
           "heap (mallinfo2) after minute 2: %s" % heap_growth,
           "server exit code after SIGTERM: %s" % server_exit,
           "minutes sampled outside the configured state (not ready, or not one mapping per model): %s"
           % (", ".join(map(str, unsettled)) if unsettled else "none")]
ok = unexpected == 0 and (growth is None or growth <= 5.0) and server_exit == "0" and not unsettled
verdict.append("verdict: %s" % ("PASS" if ok else "FAIL"))
text = "\n".join(lines + verdict) + "\n"
with open(os.path.join(out, "report.md"), "w") as f:
    f.write(text)
print(text)
sys.exit(0 if ok else 1)
PY
