#!/usr/bin/env bash
# The attacks of issue 13, re-run against the fixed binaries: loopback only, every loop bounded
# in count and time (about 6 minutes on 2 cores). Prints a table (and writes
# out/attack/report.md): per attack, how many were sent, what must happen, what happened.
#   scripts/attack.sh
# Environment: CPFLOC_BUILD_DIR (build), CPFLOC_DATASETS (../shared/datasets),
#   CPFLOC_ATTACK_SERVER_FLAGS (extra flags for every server, e.g. "--admin-listen 127.0.0.1:0"),
#   CPFLOC_ADMIN_ADDRESS (ModelAdmin address; default: line 3 of the port file when the server
#   writes one, else the gRPC address).
set -euo pipefail
cd "$(dirname "$0")/.."
export CPFLOC_BUILD_DIR=${CPFLOC_BUILD_DIR:-build}
export CPFLOC_DATASETS=${CPFLOC_DATASETS:-$(cd .. && pwd)/shared/datasets}
exec nice -n 10 /usr/bin/python3 - "$@" <<'PY'
import collections, json, os, random, shutil, signal, socket, subprocess, sys, tempfile, threading, time
sys.path.insert(0, "scripts")
import reliability_client as rc

build = os.environ["CPFLOC_BUILD_DIR"]
castle = os.path.join(os.environ["CPFLOC_DATASETS"], "strecha_castle_p30")
cpfloc = os.path.join(build, "src/tools/cpfloc")
server_bin = os.path.join(build, "server/cpfloc-server")
client_bin = os.path.join(build, "client/cpfloc-client")
extra_flags = os.environ.get("CPFLOC_ATTACK_SERVER_FLAGS", "").split()
out = "out/attack"
shutil.rmtree(out, ignore_errors=True)
os.makedirs(out)
grpc, pb, pb_grpc = rc.stubs()
rows = []


def row(attack, count, expected, observed, ok):
    rows.append((attack, count, expected, observed, "pass" if ok else "FAIL"))
    print("%-4s %s: %s" % ("ok" if ok else "FAIL", attack, observed), flush=True)


class Server:
    def __init__(self, name, args, launcher=(), listen="127.0.0.1:0"):
        self.dir = os.path.join(out, name)
        os.makedirs(self.dir, exist_ok=True)
        ports = os.path.join(self.dir, "ports.txt")
        if os.path.exists(ports):
            os.remove(ports)  # a previous server of the same name wrote one
        self.log = open(os.path.join(self.dir, "server.log"), "w")
        self.proc = subprocess.Popen(list(launcher) + [server_bin, "--listen", listen, "--metrics-listen", "127.0.0.1:0",
                                      "--port-file", ports] + args + extra_flags, stdout=self.log, stderr=subprocess.STDOUT)
        for _ in range(600):
            wanted_lines = 3 if "--admin-listen" in args + extra_flags else 2
            if os.path.exists(ports) and open(ports).read().count("\n") >= wanted_lines:
                break
            if self.proc.poll() is not None:
                raise SystemExit("server %s exited: %s" % (name, open(self.log.name).read()))
            time.sleep(0.1)
        lines = open(ports).read().split("\n")
        self.address, self.metrics = lines[0], lines[1]
        self.admin = os.environ.get("CPFLOC_ADMIN_ADDRESS") or (lines[2] if len(lines) > 2 and lines[2] else self.address)
        self.channel = grpc.insecure_channel(self.address, options=[("grpc.max_send_message_length", 64 << 20)])
        self.stub = pb_grpc.LocalizationStub(self.channel)
        self.admin_stub = pb_grpc.ModelAdminStub(grpc.insecure_channel(self.admin))

    def alive(self):
        try:
            self.stub.ListModels(pb.ListModelsRequest(), timeout=10)
            return self.proc.poll() is None
        except grpc.RpcError:
            return False

    def rss_kb(self):
        with open("/proc/%d/status" % self.proc.pid) as f:
            return int([l for l in f if l.startswith("VmRSS")][0].split()[1])

    def http(self, path):
        host, port = self.metrics.rsplit(":", 1)
        with socket.create_connection((host, int(port)), timeout=5) as s:
            s.sendall(("GET %s HTTP/1.0\r\n\r\n" % path).encode())
            data = b""
            while True:
                chunk = s.recv(65536)
                if not chunk:
                    return data.decode(errors="replace")
                data += chunk

    def metric(self, series):
        for line in self.http("/metrics").split("\n"):
            if line.startswith(series + " "):
                return float(line.split()[-1])
        return -1

    def stop(self, sig=signal.SIGTERM, timeout=60):
        start = time.time()
        self.proc.send_signal(sig)
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = -1
        return code, time.time() - start


def status_of(call):
    try:
        call()
        return "OK"
    except grpc.RpcError as e:
        return e.code().name


def connections(address, count):
    host, port = address.rsplit(":", 1)
    socks = []
    for _ in range(count):
        try:
            socks.append(socket.create_connection((host, int(port)), timeout=2))
        except OSError:
            pass
    return socks


model = os.path.join(out, "castle.cpfm")
subprocess.run([cpfloc, "-q", "build", "--sparse", castle + "/map", "--database", castle + "/map/database.db",
                "--out", model], check=True)
good = rc.load_query(castle, pb)
queries = [castle + "/queries/queries_with_intrinsics.txt", castle + "/queries/query_features.db"]

# ModelAdmin is not served on the public port: the main server gets its own admin listener (line
# 3 of its port file), as a deployment has.
main = Server("main", ["--workers", "2", "--model", "castle=" + model, "--model", "churn=" + model,
                       "--admin-listen", "127.0.0.1:0", "--admin-allowed-root", os.path.abspath(out)])
unary = main.channel.unary_unary("/cpfloc.v1.Localization/Localize")
stream = main.channel.stream_stream("/cpfloc.v1.Localization/LocalizeStream")

# 1-2. Unparseable requests.
garbage = b"\x0a\xff\xff\xff\x0f" + bytes(64)
got = [status_of(lambda: unary(garbage if i % 2 else bytes([0x0a, 0x80]) + os.urandom(100), timeout=10)) for i in range(200)]
row("unparseable unary request", 200, "INVALID_ARGUMENT", "%d INVALID_ARGUMENT" % got.count("INVALID_ARGUMENT"),
    got.count("INVALID_ARGUMENT") == 200)
ok = 0
for trial in range(20):
    answered = []
    try:
        for r in stream(iter([good.SerializeToString(), garbage, good.SerializeToString()]), timeout=30):
            answered.append(r)
    except grpc.RpcError as e:
        if e.code().name == "INVALID_ARGUMENT" and "frame 2" in e.details() and len(answered) == 1:
            ok += 1
row("garbage LocalizeStream frame (good, garbage, good)", 20, "INVALID_ARGUMENT naming frame 2, 1 answer",
    "%d of 20" % ok, ok == 20)

# 3. Bad fields, absurd distortion, unknown models (unary and as stream frames).
cases = rc.bad_requests(pb, good)
wrong = []
for kind, expected, data in cases:
    for _ in range(10):
        s = status_of(lambda: unary(data, timeout=30))
        if s != expected:
            wrong.append("%s: %s" % (kind, s))
        s = status_of(lambda: list(stream(iter([good.SerializeToString(), data]), timeout=30)))
        if s != expected:
            wrong.append("%s (stream): %s" % (kind, s))
row("bad fields / distortion k=1e10, -1e6, 1e300 / unknown model", 20 * len(cases), "each its documented status",
    "%d wrong" % len(wrong) + (": " + "; ".join(sorted(set(wrong))[:3]) if wrong else ""), not wrong)
full = pb.LocalizeRequest()
full.CopyFrom(good)
f, cx, cy, k = full.intrinsics.params
full.intrinsics.model = "FULL_OPENCV"
del full.intrinsics.params[:]
full.intrinsics.params.extend([f, f, cx, cy, k, 0, 0, 0, 0, 0, 0, 0])
answer = main.stub.Localize(full, timeout=30)
row("FULL_OPENCV intrinsics (the list, docs and code agree)", 1, "accepted, localized", "success=%s" % answer.success,
    answer.success)
big = pb.LocalizeRequest()
big.CopyFrom(good)
big.descriptors = bytes(20 << 20)
s = status_of(lambda: unary(big.SerializeToString(), timeout=30))
row("message above max_message_bytes (20 MB)", 1, "RESOURCE_EXHAUSTED", s, s == "RESOURCE_EXHAUSTED")

# 4. Corrupt models, loaded three ways. A refusal counts only with a code of the model's
# validation, so that an unreachable or unserved ModelAdmin cannot pass the row; and a good file
# must load through the same calls first.
validation_codes = ("INVALID_ARGUMENT", "FAILED_PRECONDITION", "DATA_LOSS", "OUT_OF_RANGE")
good_path = os.path.abspath(os.path.join(out, "good-copy.cpfm"))  # ModelAdmin takes absolute paths only
shutil.copyfile(model, good_path)
admin_works = (status_of(lambda: main.admin_stub.LoadModel(pb.LoadModelRequest(name="good", path=good_path), timeout=60)) == "OK"
               and status_of(lambda: main.admin_stub.ReloadModel(pb.ReloadModelRequest(name="churn", path=good_path), timeout=60)) == "OK"
               and status_of(lambda: main.admin_stub.UnloadModel(pb.UnloadModelRequest(name="good"), timeout=60)) == "OK")
refused_codes = collections.Counter()
data = open(model, "rb").read()
rng = random.Random(13)
refused = {"LoadModel": 0, "ReloadModel": 0, "inspect --verify": 0}
corrupt_count = 40
for i in range(corrupt_count):
    b = bytearray(data)
    kind = i % 4
    if kind == 0:
        b = b[:rng.randrange(len(b))]                       # truncated
    elif kind == 1:
        for _ in range(8):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)  # bit flips anywhere
    elif kind == 2:
        for j in range(rng.randrange(64)):
            b[j] = rng.randrange(256)                          # header garbage
    else:
        pos = rng.randrange(len(b) - 8)
        b[pos:pos + 8] = (0xFFFFFFFFFFFFFFFF).to_bytes(8, "little")  # huge counts / offsets
    path = os.path.abspath(os.path.join(out, "corrupt-%d.cpfm" % i))
    open(path, "wb").write(bytes(b))
    for call, request in (("LoadModel", lambda: main.admin_stub.LoadModel(pb.LoadModelRequest(name="bad%d" % i, path=path), timeout=60)),
                          ("ReloadModel", lambda: main.admin_stub.ReloadModel(pb.ReloadModelRequest(name="churn", path=path), timeout=60))):
        code = status_of(request)
        refused_codes[code] += 1
        if code in validation_codes:
            refused[call] += 1
    if subprocess.run([cpfloc, "inspect", "--verify", path], capture_output=True).returncode == 1:
        refused["inspect --verify"] += 1
    os.remove(path)
alive = main.alive() and status_of(lambda: main.stub.Localize(good, timeout=30)) == "OK"
row("corrupt model files (truncated, bit flips, header, huge counts)", "%d x 3 ways" % corrupt_count,
    "a good copy loads; all refused by validation, castle still served",
    "good copy %s; " % ("loaded" if admin_works else "NOT loaded") + ", ".join("%s %d" % kv for kv in refused.items())
    + " (codes: %s), alive=%s" % (", ".join("%s %d" % kv for kv in sorted(refused_codes.items())), alive),
    admin_works and alive and all(v == corrupt_count for v in refused.values()))

# 5. SIGHUP and reload storms under load; RSS (after a warm-up load: freed memory is kept for
# reuse up to retain_freed_memory_mb, docs/SERVER.md).
subprocess.run([client_bin, "load", "--server", main.address, "--model", "castle", "--queries", queries[0],
                "--features", queries[1], "--max", "--concurrency", "4", "--duration", "15", "--json"],
               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
rss_before = main.rss_kb()
load = subprocess.Popen([client_bin, "load", "--server", main.address, "--model", "castle", "--queries", queries[0],
                         "--features", queries[1], "--max", "--concurrency", "4", "--duration", "40", "--json"],
                        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
time.sleep(2)
sighups = reloads = reload_failures = 0
end = time.time() + 35
while time.time() < end:
    main.proc.send_signal(signal.SIGHUP)
    sighups += 1
    if sighups % 3 == 0:
        reloads += 1
        if status_of(lambda: main.admin_stub.ReloadModel(pb.ReloadModelRequest(name="castle"), timeout=60)) != "OK":
            reload_failures += 1
    time.sleep(0.1)
report = json.loads(load.communicate(timeout=120)[0])
rss_after = main.rss_kb()
row("SIGHUP + ReloadModel storm under closed-loop load (40 s)", "%d SIGHUPs, %d reloads, %d requests" %
    (sighups, reloads, report["requests"]), "0 failed requests, 0 failed reloads",
    "%d failed requests, %d failed reloads" % (report["errors"], reload_failures),
    report["errors"] == 0 and reload_failures == 0)
row("RSS across the storm", 1, "flat (< 10 % growth)", "%.1f -> %.1f MB" % (rss_before / 1024, rss_after / 1024),
    rss_after <= rss_before * 1.10)

# 6. The client against a server that stops mid-run (--attempts 1).
load = subprocess.Popen([client_bin, "load", "--server", main.address, "--model", "castle", "--queries", queries[0],
                         "--features", queries[1], "--max", "--concurrency", "2", "--duration", "8", "--attempts", "1",
                         "--json"], stdout=subprocess.PIPE, stderr=open(os.path.join(out, "stopped-load.err"), "w"))
served = main.metric('cpfloc_requests_total{model="castle",status="OK"}')
for _ in range(300):  # until the load is being answered (its start is slow on a busy machine)
    time.sleep(0.1)
    if main.metric('cpfloc_requests_total{model="castle",status="OK"}') >= served + 4:
        break
idle_channel = grpc.insecure_channel(main.address)
pb_grpc.LocalizationStub(idle_channel).ListModels(pb.ListModelsRequest(), timeout=10)  # an idle client
code, seconds = main.stop(signal.SIGTERM)
report = json.loads(load.communicate(timeout=60)[0])
row("SIGTERM under load with an idle client connected", 1, "exit 0 at once (grace 10 s)",
    "exit %d after %.1f s" % (code, seconds), code == 0 and seconds < 5)
row("cpfloc-client load --attempts 1 (8 s), server stopped once it answers", report["requests"],
    "back-off: a few requests per slot after the stop, counted apart",
    "%d connection failures of %d requests, %.1f s backed off" % (report["connection_failures"], report["requests"],
                                                                  report["connection_backoff_seconds"]),
    report["connection_failures"] <= 40 and report["errors_by_status"].get("UNAVAILABLE", 0) == report["connection_failures"])

# 7. SIGTERM with an idle stream open; calls during the drain.
drain = Server("drain", ["--workers", "1", "--shutdown-grace", "30", "--model", "castle=" + model])
release_idle = threading.Event()


def idle_frames():  # a stream that sends nothing until released
    release_idle.wait(60)
    return
    yield


idle_stream = drain.stub.LocalizeStream(idle_frames(), timeout=60)
time.sleep(0.5)
futures = [drain.stub.Localize.future(good, timeout=60) for _ in range(8)]
time.sleep(0.3)
start = time.time()
drain.proc.send_signal(signal.SIGTERM)
late = [status_of(lambda: drain.stub.Localize(good, timeout=10)) for _ in range(10)]
code = drain.proc.wait(60)
seconds = time.time() - start
idle_status = status_of(lambda: list(idle_stream))
release_idle.set()
queued = [status_of(f.result) for f in futures]
row("SIGTERM with an idle stream open, 8 requests queued (grace 30 s)", 1, "idle stream UNAVAILABLE, exit once the queue is done",
    "stream %s, queued %s, exit %d after %.1f s" % (idle_status, "/".join(sorted(set(queued))), code, seconds),
    idle_status == "UNAVAILABLE" and code == 0 and seconds < 20 and set(queued) <= {"OK", "UNAVAILABLE"})
row("calls arriving during the drain", len(late), "UNAVAILABLE (retryable), never CANCELLED",
    ", ".join("%s %d" % (s, late.count(s)) for s in sorted(set(late))), set(late) <= {"OK", "UNAVAILABLE"})

# 8. Descriptor exhaustion: soft and hard limit 128, 200 plain TCP connections.
for variant, config in (("automatic cap", "workers: 1\n"), ("cap above the limit (EMFILE)", "workers: 1\nlimits: {max_connections: 1000}\n")):
    path = os.path.join(out, "emfile.yaml")
    open(path, "w").write(config)
    s = Server("emfile", ["--config", path, "--model", "castle=" + model], launcher=["/usr/bin/prlimit", "--nofile=128:128", "--"])
    flood = connections(s.address, 200)
    time.sleep(0.5)
    scrape = connections(s.metrics, 1)
    time.sleep(2)
    for c in flood + scrape:
        c.close()
    answered = False
    for _ in range(20):
        try:
            grpc_channel = grpc.insecure_channel(s.address, options=[("grpc.use_local_subchannel_pool", 1)])
            pb_grpc.LocalizationStub(grpc_channel).ListModels(pb.ListModelsRequest(), timeout=5)
            answered = True
            break
        except grpc.RpcError:
            time.sleep(0.5)
    errors = s.metric('cpfloc_accept_errors_total{listener="metrics"}')
    refused_connections = s.metric("cpfloc_connections_refused_total")
    code, _ = s.stop()
    row("fd limit 128, 200 TCP connections, then a new client (%s)" % variant, 200,
        "new clients answered; metrics loop backs off", "answered=%s, refused %d, metrics accept errors %d, exit %d" %
        (answered, refused_connections, errors, code), answered and errors < 100 and code == 0)

# 9. The same on the TLS port (gRPC's own listener): the watchdog.
certs = os.path.join(out, "certs")
os.makedirs(certs, exist_ok=True)
for cmd in (["req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-keyout",
             certs + "/key.pem", "-out", certs + "/cert.pem", "-days", "2", "-subj", "/CN=localhost",
             "-addext", "subjectAltName=IP:127.0.0.1"],):
    subprocess.run(["/usr/bin/openssl"] + cmd, check=True, capture_output=True)
path = os.path.join(out, "tls.yaml")
open(path, "w").write("workers: 1\nlistener_stall_seconds: 2\nshutdown_grace_seconds: 1\ntls: {cert_file: %s/cert.pem, key_file: %s/key.pem}\n" % (certs, certs))
s = Server("tls", ["--config", path, "--model", "castle=" + model], launcher=["/usr/bin/prlimit", "--nofile=128:128", "--"])
flood = connections(s.address, 200)
time.sleep(0.5)
for c in flood:
    c.close()
waiting = connections(s.address, 1)
start = time.time()
try:
    code = s.proc.wait(30)
except subprocess.TimeoutExpired:
    code = None
    s.stop()
row("TLS port: fd limit 128, 200 TCP connections, then a new client", 200,
    "gRPC's listener dies (1.51); watchdog: readiness fails, exit 3",
    "exit %s %.1f s after the new client" % (code, time.time() - start), code == 3)

# 10. Repository version order.
repo = os.path.join(out, "repository")
for rel in ("long/10", "long/100000000000000000000", "twice/3", "twice/7", "twice/07"):
    os.makedirs(os.path.join(repo, rel))
    os.symlink(os.path.abspath(model), os.path.join(repo, rel, "model.cpfm"))
s = Server("repository", ["--model-repository", repo])
served = {m.name: m.version for m in s.stub.ListModels(pb.ListModelsRequest(), timeout=10).models}
s.stop()
row("repository versions 10 vs 100000000000000000000; 7 vs 07", 2, "long@100000000000000000000, twice@3 (7/07 refused)",
    ", ".join("%s@%s" % kv for kv in sorted(served.items())), served == {"long": "100000000000000000000", "twice": "3"})

# 11. The tools.
start = time.time()
r = subprocess.run([cpfloc, "build", "--sparse", castle + "/map", "--database", castle + "/map/database.db", "--out",
                    os.path.join(out, "words.cpfm"), "--words", "100000000"], capture_output=True, text=True)
row("cpfloc build --words 100000000", 1, "refused at once, exit 1", "exit %d after %.1f s: %s" %
    (r.returncode, time.time() - start, r.stderr.strip()[:80]), r.returncode == 1 and time.time() - start < 10)
r = subprocess.run([cpfloc, "compare", "--model", model, "--sparse", castle + "/map", "--database",
                    castle + "/map/database.db", "--queries", queries[0], "--features", queries[1], "--reference",
                    castle + "/queries/reference_poses.txt", "--json"], capture_output=True, text=True)
tool = subprocess.run([sys.executable, "-m", "json.tool"], input=r.stdout, capture_output=True, text=True)
row("cpfloc compare --json piped into python3 -m json.tool", 1, "stdout is JSON only", "json.tool exit %d" % tool.returncode,
    r.returncode == 0 and tool.returncode == 0)

lines = ["| attack | count | must | observed | result |", "|---|---|---|---|---|"]
lines += ["| %s | %s | %s | %s | %s |" % r for r in rows]
failed = sum(1 for r in rows if r[4] != "pass")
lines.append("")
lines.append("%d passed, %d failed" % (len(rows) - failed, failed))
text = "\n".join(lines) + "\n"
open(os.path.join(out, "report.md"), "w").write(text)
print(text)
sys.exit(1 if failed else 0)
PY
