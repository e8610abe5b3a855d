#!/usr/bin/env python3
"""A cpfloc cluster on one machine: 3 cpfloc-server replicas in 2 shards (castle on two replicas,
fountain + south_building on one), HAProxy in front (deploy/haproxy/haproxy.cfg), all on 127.0.0.1.
scripts/cluster_demo.sh runs the whole demo; ctest runs `--quick` (deploy_tests.haproxy_cluster).

What it does (and, as a test, asserts):
  1. builds the models from ../shared/datasets (kept in the work folder for the next run) and lays
     out one model repository per shard (<repo>/<name>/<version>/model.cpfm);
  2. starts the replicas, castle-2 with a damaged castle file (FAILED: /readyz 503), and HAProxy;
     the proxy keeps castle-2 out of rotation (it gets no request), then the good file is moved
     in and SIGHUP sent: castle-2 becomes ready and joins;
  3. routing through the proxy with the C++ client: each model answered by its own map (the
     response names it), an unknown model NOT_FOUND from the proxy parsed as a gRPC status, a call
     without x-cpfloc-model INVALID_ARGUMENT, a request routed as another model INVALID_ARGUMENT
     (Python grpc, when it is installed);
  4. `cpfloc-client load` through the proxy on every model while castle-1 is SIGKILLed and
     restarted on its ports: per-model requests, failures by status, retries, p50 / p99; zero
     failed requests asserted;
  5. (full demo only) proxy overhead on castle (sequential, through the proxy vs direct, paired
     per query) and throughput with 2 castle replicas vs 1, with the transport floor (bench/server/transport_bench
     --serve replicas behind the same proxy, each spending the CPU time per request that castle-1's
     worker spent), every A/B interleaved; beside each throughput figure the CPU per answered
     request of the replicas, HAProxy and the load client (where the two cores go).
Everything it starts is stopped at the end. Exit 0 pass, 1 fail, 77 skipped (haproxy or a
dataset missing and CI is not true)."""
import argparse
import json
import os
import resource
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

SKIP = 77
SOURCE = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
DATASETS = {"castle": "strecha_castle_p30", "fountain": "strecha_fountain_p11", "south_building": "south_building"}
PROCESSES = []  # everything started, stopped at exit
HAPROXY_CONFIG = [os.path.join(SOURCE, "deploy", "haproxy", "haproxy.cfg")]  # --haproxy-config


def log(message):
    print("cluster: " + message, flush=True)


def fail(message):
    print("FAIL: " + message, flush=True)
    stop_all()
    sys.exit(1)


def skip_or_fail(message):
    if os.environ.get("CI") == "true":
        fail(message + " (required when CI=true)")
    print("SKIP: " + message, flush=True)
    sys.exit(SKIP)


def stop_all():
    for process in reversed(PROCESSES):
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
    PROCESSES.clear()


def cpu_seconds(pid):
    """User + system CPU seconds a process has used so far (/proc/PID/stat)."""
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def http_get(address, path):
    """(status, body) of GET http://address/path; (0, error) when it cannot connect."""
    try:
        with urllib.request.urlopen("http://%s%s" % (address, path), timeout=5) as response:
            return response.status, response.read().decode()
    except urllib.error.HTTPError as error:
        return error.code, error.read().decode()
    except OSError as error:
        return 0, str(error)


def requests_by_status(metrics_text, model):
    """cpfloc_requests_total{model=MODEL,status=S} -> {S: count}."""
    out = {}
    prefix = 'cpfloc_requests_total{model="%s",status="' % model
    for line in metrics_text.splitlines():
        if line.startswith(prefix):
            status = line[len(prefix):].split('"')[0]
            out[status] = out.get(status, 0) + int(float(line.split()[-1]))
    return out


class Replica:
    """One cpfloc-server process serving a shard's repository; restarts keep its ports."""

    def __init__(self, name, binary, repository, work, workers):
        self.name, self.binary, self.repository, self.work, self.workers = name, binary, repository, work, workers
        self.process = None
        self.address = self.metrics = None

    def start(self):
        port_file = os.path.join(self.work, self.name + ".ports")
        if os.path.exists(port_file):
            os.remove(port_file)
        listen = self.address or "127.0.0.1:0"
        metrics = self.metrics or "127.0.0.1:0"
        log_file = open(os.path.join(self.work, self.name + ".log"), "a")
        self.process = subprocess.Popen(
            [self.binary, "--listen", listen, "--metrics-listen", metrics, "--model-repository", self.repository,
             "--workers", str(self.workers), "--shutdown-grace", "10", "--port-file", port_file],
            stdout=log_file, stderr=subprocess.STDOUT)
        PROCESSES.append(self.process)
        for _ in range(3000):
            if os.path.exists(port_file) or self.process.poll() is not None:
                break
            time.sleep(0.01)
        if not os.path.exists(port_file):
            fail("replica %s did not start (exit %s; log %s)" % (self.name, self.process.poll(), log_file.name))
        with open(port_file) as f:
            lines = f.read().split("\n")
        self.address, self.metrics = lines[0], lines[1]
        return self

    def health_port(self):
        return self.metrics.rsplit(":", 1)[1]

    def kill(self):
        self.process.send_signal(signal.SIGKILL)
        self.process.wait()

    def stop(self):
        self.process.send_signal(signal.SIGTERM)
        return self.process.wait(timeout=30)

    def memory(self):
        """(resident bytes, mapped model bytes) of the process."""
        with open("/proc/%d/status" % self.process.pid) as f:
            rss = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmRSS:"))
        mapped = sum(float(line.split()[-1]) for line in http_get(self.metrics, "/metrics")[1].splitlines()
                     if line.startswith("cpfloc_model_mapped_bytes{"))
        return rss, int(mapped)

    def requests(self, model):
        return requests_by_status(http_get(self.metrics, "/metrics")[1], model)


class Proxy:
    """HAProxy with deploy/haproxy/haproxy.cfg, the replicas' addresses from the environment."""

    def __init__(self, work, env_servers, name="haproxy"):
        self.work = work
        self.socket = os.path.join(work, name + ".sock")
        self.address = "127.0.0.1:%d" % free_port()
        env = dict(os.environ, CPFLOC_PROXY_LISTEN=self.address, CPFLOC_PROXY_ADMIN_SOCKET=self.socket,
                   CPFLOC_PROXY_DIR=os.path.join(SOURCE, "deploy", "haproxy"))
        env.update(env_servers)
        # glibc must keep HAProxy's freed 1 MB buffers (see haproxy.cfg): read at its first malloc.
        env.setdefault("MALLOC_TRIM_THRESHOLD_", "268435456")
        env.setdefault("MALLOC_MMAP_THRESHOLD_", "33554432")
        config = HAPROXY_CONFIG[0]
        if os.path.exists(self.socket):
            os.remove(self.socket)
        self.log_path = os.path.join(work, name + ".log")
        self.process = subprocess.Popen(["haproxy", "-db", "-f", config], env=env,
                                        stdout=open(self.log_path, "w"), stderr=subprocess.STDOUT)
        PROCESSES.append(self.process)
        for _ in range(500):
            if os.path.exists(self.socket) or self.process.poll() is not None:
                break
            time.sleep(0.01)
        if not os.path.exists(self.socket):
            fail("haproxy did not start (log %s)" % self.log_path)

    def command(self, text):
        with socket.socket(socket.AF_UNIX) as s:
            s.connect(self.socket)
            s.sendall((text + "\n").encode())
            chunks = []
            while True:
                chunk = s.recv(65536)
                if not chunk:
                    break
                chunks.append(chunk)
        return b"".join(chunks).decode()

    def states(self):
        """{(backend, server): status} from `show stat` (UP, DOWN, MAINT, ...)."""
        lines = self.command("show stat").splitlines()
        header = lines[0].lstrip("# ").split(",")
        out = {}
        for line in lines[1:]:
            row = dict(zip(header, line.split(",")))
            if row.get("svname") not in (None, "FRONTEND", "BACKEND"):
                out[(row["pxname"], row["svname"])] = row["status"].split(" ")[0]
        return out

    def wait_for(self, backend, server, wanted, seconds=30):
        for _ in range(int(seconds * 20)):
            state = self.states().get((backend, server))
            if state == wanted:
                return
            time.sleep(0.05)
        fail("haproxy: %s/%s is %s, not %s after %d s" % (backend, server, self.states().get((backend, server)),
                                                          wanted, seconds))

    def cpu_seconds(self):
        return cpu_seconds(self.process.pid)

    def logged_calls(self):
        """HAProxy's log lines of calls that were not normal (option dontlog-normal): how many it
        redispatched to another replica (retries field "+N") and how many failed, by status."""
        out = {"redispatched": 0, "failed_by_status": {}}
        with open(self.log_path, errors="replace") as f:
            for line in f:
                words = line.split()
                # httplog: ... backend/server Tq/Tw/Tc/Tr/Ta STATUS BYTES - - FLAGS conns/.../RETRIES ...
                for i, word in enumerate(words[:-6]):
                    if word.count("/") == 4 and words[i + 1].lstrip("-").isdigit():
                        status, flags, retries = words[i + 1], words[i + 5], words[i + 6].split("/")[-1]
                        if retries.startswith("+"):
                            out["redispatched"] += 1
                        if status != "200" or flags != "----":
                            key = status + " " + flags
                            out["failed_by_status"][key] = out["failed_by_status"].get(key, 0) + 1
                        break
        return out

    def set_state(self, backend, server, state):
        self.command("set server %s/%s state %s" % (backend, server, state))


class Cluster:
    def __init__(self, args):
        self.args = args
        build = args.build_dir
        self.cpfloc = os.path.join(build, "src", "tools", "cpfloc")
        self.server = os.path.join(build, "server", "cpfloc-server")
        self.client = os.path.join(build, "client", "cpfloc-client")
        self.work = args.work
        os.makedirs(self.work, exist_ok=True)

    def dataset(self, model):
        return os.path.join(self.args.datasets, DATASETS[model])

    def queries(self, model):
        d = os.path.join(self.dataset(model), "queries")
        return ["--queries", os.path.join(d, "queries_with_intrinsics.txt"),
                "--features", os.path.join(d, "query_features.db")]

    def build_model(self, model):
        out = os.path.join(self.work, "models", model + ".cpfm")
        if not os.path.exists(out):
            os.makedirs(os.path.dirname(out), exist_ok=True)
            log("building the %s model" % model)
            d = os.path.join(self.dataset(model), "map")
            subprocess.run([self.cpfloc, "build", "--sparse", d, "--database", os.path.join(d, "database.db"),
                            "--out", out], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return out

    def repository(self, shard, models, damaged=()):
        """<work>/<shard>/<name>/1/model.cpfm; the `damaged` ones are a file that fails validation."""
        root = os.path.join(self.work, "repos", shard)
        shutil.rmtree(root, ignore_errors=True)
        for model in models:
            folder = os.path.join(root, model, "1")
            os.makedirs(folder)
            target = os.path.join(folder, "model.cpfm")
            if model in damaged:
                with open(self.models[model], "rb") as f:
                    head = bytearray(f.read(1 << 20))
                head[4096:4160] = b"\x5a" * 64
                with open(target, "wb") as f:
                    f.write(head)
            else:
                os.symlink(self.models[model], target)
        return root

    def run_client(self, *args, check_json=True):
        result = subprocess.run([self.client, "--quiet"] + list(args), capture_output=True, text=True)
        if check_json:
            try:
                return result.returncode, json.loads(result.stdout), result.stderr
            except json.JSONDecodeError:
                fail("cpfloc-client %s printed no JSON (exit %d): %s %s" % (" ".join(args), result.returncode,
                                                                           result.stdout, result.stderr))
        return result.returncode, result.stdout, result.stderr

    def localize_one(self, target, model, queries_of=None):
        """cpfloc-client localize of the first query of `queries_of` (default: the model's own);
        (exit, first JSON object or None, stderr)."""
        d = os.path.join(self.dataset(queries_of or model), "queries")
        with open(os.path.join(d, "queries_with_intrinsics.txt")) as f:
            first = f.readline().split()[0]
        code, out, err = self.run_client("localize", "--server", target, "--model", model, "--queries",
                                         os.path.join(d, "queries_with_intrinsics.txt"), "--features",
                                         os.path.join(d, "query_features.db"), "--json", first, check_json=False)
        try:
            return code, json.loads(out.splitlines()[0]) if out.strip() else None, err
        except json.JSONDecodeError:
            return code, None, err

    def single_query_lists(self, model):
        """One query list per query of `model` (a file of one line each, in the work folder)."""
        d = os.path.join(self.dataset(model), "queries")
        with open(os.path.join(d, "queries_with_intrinsics.txt")) as f:
            lines = [line for line in f if line.strip() and not line.startswith("#")]
        lists = []
        for i, line in enumerate(lines):
            path = os.path.join(self.work, "%s_query_%d.txt" % (model, i))
            with open(path, "w") as f:
                f.write(line)
            lists.append(["--queries", path, "--features", os.path.join(d, "query_features.db")])
        return lists

    def load(self, target, model, concurrency, seconds, extra=(), queries=None):
        return subprocess.Popen([self.client, "--quiet", "load", "--server", target, "--model", model,
                                 *(queries or self.queries(model)), "--concurrency", str(concurrency), "--max",
                                 "--duration", str(seconds), "--json", *extra], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)


def finish_load(process, what):
    out, err = process.communicate(timeout=600)
    for line in err.splitlines():
        if line.startswith("cpfloc-client load: first "):
            log("%s: %s" % (what, line[len("cpfloc-client load: "):]))
    try:
        return json.loads(out)
    except json.JSONDecodeError:
        fail("load %s printed no report (exit %d): %s" % (what, process.returncode, err[-2000:]))


def check_routing(c, proxy):
    for model in c.served:
        code, result, err = c.localize_one(proxy.address, model)
        if code != 0 or result is None or result.get("model") != model or not result.get("success"):
            fail("localize %s through the proxy: exit %d, %s %s" % (model, code, result, err))
    log("routing: %s each answered by its own map through the proxy" % ", ".join(c.served))
    # An unknown model: the proxy's own Trailers-Only answer, read by our client as NOT_FOUND.
    code, _, err = c.localize_one(proxy.address, "atlantis", queries_of="castle")
    if code != 1 or "NOT_FOUND" not in err or "no shard serves model 'atlantis'" not in err:
        fail("unknown model through the proxy: exit %d, %s" % (code, err))
    log("unknown model: the client reports %s" % err.strip().splitlines()[-1])
    try:
        import grpc  # noqa: F401  (Debian python3-grpcio)
    except ImportError:
        log("python3 grpc missing: the no-metadata / mismatched-metadata checks are left to server_tests")
        return
    import grpc
    with grpc.insecure_channel(proxy.address) as channel:
        call = channel.unary_unary("/cpfloc.v1.Localization/Localize")
        # field 1 (model) = "fountain": a tiny LocalizeRequest, routed by its metadata as castle.
        request = b"\x0a\x08fountain"
        for metadata, wanted, text in [((), grpc.StatusCode.INVALID_ARGUMENT, "no x-cpfloc-model metadata"),
                                       ((("x-cpfloc-model", "castle"),), grpc.StatusCode.INVALID_ARGUMENT,
                                        "x-cpfloc-model metadata is 'castle' but the request's model is 'fountain'")]:
            try:
                call(request, timeout=10, metadata=metadata)
                fail("metadata %s was accepted" % (metadata,))
            except grpc.RpcError as error:
                if error.code() != wanted or text not in error.details():
                    fail("metadata %s: %s %s" % (metadata, error.code(), error.details()))
    log("bad metadata: none -> INVALID_ARGUMENT from the proxy; castle for a fountain request -> "
        "INVALID_ARGUMENT from the castle replica (never the wrong map)")


def kill_and_restart_under_load(c, proxy, castle_1, seconds, kill_at, restart_at):
    loads = {model: c.load(proxy.address, model, 4 if model == "castle" else 1, seconds) for model in c.served}
    time.sleep(kill_at)
    castle_1.kill()
    log("SIGKILL castle-1 at %.0f s of load" % kill_at)
    time.sleep(restart_at - kill_at)
    castle_1.start()
    log("castle-1 restarted on %s at %.0f s" % (castle_1.address, restart_at))
    reports = {model: finish_load(p, model) for model, p in loads.items()}
    return reports


def print_load_table(reports):
    print("model            requests      ok  failed  retries  failures by status           p50 ms   p99 ms")
    for model, r in reports.items():
        print("%-16s %8d %7d %7d %8d  %-26s %7.2f %8.2f" % (
            model, r["requests"], r["ok"], r["errors"], r["retries"], json.dumps(r["errors_by_status"]) or "{}",
            r["latency_ms"]["p50"], r["latency_ms"]["p99"]))


def interleaved(rounds, variants):
    """{name: [result per round]}, running every variant once per round, in turn."""
    out = {name: [] for name in variants}
    for _ in range(rounds):
        for name, run in variants.items():
            out[name].append(run())
    return out


def overhead_and_scaling(c, proxy, direct_target, seconds, rounds, replica_pids, prefix="", sequential_done=None):
    """Sequential castle p50 direct vs through the proxy (castle-2 out of rotation), and the
    throughput (4 in flight) through the proxy with 1 and 2 castle replicas; every A/B
    interleaved over `rounds` (sequential_done() is called between the two). The overhead is
    paired per query: each round runs every castle query alone, direct then through the proxy,
    and the overhead is the median of those per-query differences of p50. (A p50 over all six
    queries mixed jumps between the queries' own latencies, several ms apart, as the mix of a
    run shifts: that noise was larger than the 0.5 ms being measured.) Beside each throughput
    run: the CPU milliseconds per answered request of the replicas (replica_pids), the proxy and
    the load client, i.e. where the two cores go. Keys are prefixed with `prefix`."""
    single_queries = c.single_query_lists("castle")
    per_query_seconds = max(1.5, seconds / 2.0)

    def sequential(target, queries):
        r = finish_load(c.load(target, "castle", 1, per_query_seconds, queries=queries), prefix + "sequential")
        if r["errors"]:
            fail("sequential run on %s: %d errors %s" % (target, r["errors"], r["errors_by_status"]))
        return r["latency_ms"]["p50"]

    cpu_per_request = {1: [], 2: []}

    def throughput(replicas):
        proxy.set_state("shard_castle", "castle-2", "ready" if replicas == 2 else "maint")
        if replicas == 2:
            proxy.wait_for("shard_castle", "castle-2", "UP")
        before = ([cpu_seconds(pid) for pid in replica_pids], proxy.cpu_seconds(),
                  resource.getrusage(resource.RUSAGE_CHILDREN))
        r = finish_load(c.load(proxy.address, "castle", 4, seconds), prefix + "throughput")
        after = ([cpu_seconds(pid) for pid in replica_pids], proxy.cpu_seconds(),
                 resource.getrusage(resource.RUSAGE_CHILDREN))
        if r["errors"]:
            fail("throughput run with %d replicas: %d errors %s" % (replicas, r["errors"], r["errors_by_status"]))
        ms = 1000.0 / max(r["ok"], 1)
        client = (after[2].ru_utime + after[2].ru_stime) - (before[2].ru_utime + before[2].ru_stime)
        cpu_per_request[replicas].append({"replicas": ms * sum(a - b for a, b in zip(after[0], before[0])),
                                          "proxy": ms * (after[1] - before[1]), "client": ms * client})
        return r["throughput_rps"]

    proxy.set_state("shard_castle", "castle-2", "maint")  # one replica behind the proxy
    idle = proxy.cpu_seconds()
    time.sleep(2)
    log("%sproxy CPU while idle: %.0f %%" % (prefix, 50 * (proxy.cpu_seconds() - idle)))
    direct, through_proxy = [], []  # p50 per (round, query), in the same order
    for _ in range(rounds):
        for queries in single_queries:
            direct.append(sequential(direct_target, queries))
            through_proxy.append(sequential(proxy.address, queries))
    if sequential_done:
        sequential_done()
    scaling = interleaved(rounds, {"one": lambda: throughput(1), "two": lambda: throughput(2)})
    return {prefix + "p50_direct_ms": direct, prefix + "p50_proxy_ms": through_proxy,
            prefix + "proxy_overhead_ms": [p - d for p, d in zip(through_proxy, direct)],
            prefix + "rps_one_replica": scaling["one"], prefix + "rps_two_replicas": scaling["two"],
            prefix + "scaling": [b / a for a, b in zip(scaling["one"], scaling["two"])],
            prefix + "cpu_ms_per_request_one_replica": cpu_per_request[1],
            prefix + "cpu_ms_per_request_two_replicas": cpu_per_request[2]}


def measure_floor(c, work_ms, castle_1, castle_2, seconds, rounds, localize=False):
    """The same proxy and client in front of transport_bench --serve replicas that only stay busy
    work_ms per request: what any gRPC server would show here (proxy overhead, 2-replica scaling).
    localize: the replicas localize each request in the castle model instead (transport_bench
    --localize), so the floor also carries what two localizations at once cost each other on
    these cores, without cpfloc-server's request path."""
    work = ["--localize", c.models["castle"]] if localize else ["--work-ms", "%.2f" % work_ms, "--work-clock", "cpu"]
    prefix = "lfloor_" if localize else "floor_"
    floors = [start_floor_replica(c, "%s%d" % (prefix, i), work) for i in (1, 2)]
    # The floor servers have no /readyz: their checks look at the real replicas' probes.
    proxy = Proxy(c.work, {
        "CPFLOC_CASTLE_1": floors[0][1], "CPFLOC_CASTLE_1_HEALTH_PORT": castle_1.health_port(),
        "CPFLOC_CASTLE_2": floors[1][1], "CPFLOC_CASTLE_2_HEALTH_PORT": castle_2.health_port(),
        "CPFLOC_FOUNTAIN_SOUTH_1": floors[0][1], "CPFLOC_FOUNTAIN_SOUTH_1_HEALTH_PORT": castle_1.health_port()},
        name="haproxy-" + prefix.rstrip("_"))
    proxy.wait_for("shard_castle", "castle-1", "UP")
    proxy.wait_for("shard_castle", "castle-2", "UP")
    figures = overhead_and_scaling(c, proxy, floors[0][1], seconds, rounds, [p.pid for p, _ in floors],
                                   prefix=prefix)
    for p in [proxy.process] + [p for p, _ in floors]:
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=20)
    return figures


def start_floor_replica(c, name, work):
    """A transport_bench --serve replica (one worker) doing `work` per request; (process, address)."""
    bench = os.path.join(c.args.build_dir, "bench", "server", "transport_bench")
    port_file = os.path.join(c.work, name + ".port")
    if os.path.exists(port_file):
        os.remove(port_file)
    p = subprocess.Popen([bench, *c.queries("castle"), "--serve", port_file, "--workers", "1", *work],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    PROCESSES.append(p)
    for _ in range(3000):
        if os.path.exists(port_file) and os.path.getsize(port_file) > 0:
            break
        if p.poll() is not None:
            fail("%s exited %d before serving" % (name, p.returncode))
        time.sleep(0.01)
    with open(port_file) as f:
        return p, f.readline().strip()


def check_localizing_floor(c, castle_1):
    """The localizing floor answers the castle query with the pose cpfloc-server answers (it runs
    the same localizer), so its throughput is that of real localizations."""
    p, address = start_floor_replica(c, "lfloor-check", ["--localize", c.models["castle"]])
    code, floor, err = c.localize_one(address, "castle")
    _, served, _ = c.localize_one(castle_1.address, "castle")
    p.send_signal(signal.SIGTERM)
    p.wait(timeout=20)
    if code != 0 or not floor or not floor.get("success") or not served:
        fail("localizing floor: exit %d, %s %s" % (code, floor, err))
    difference = max(abs(floor["cam_from_world"][k] - served["cam_from_world"][k]) for k in served["cam_from_world"])
    if difference > 1e-9:
        fail("localizing floor: pose differs from cpfloc-server's by %g" % difference)
    log("localizing floor (transport_bench --localize): the castle query's pose equals cpfloc-server's (%d inliers)"
        % floor["diagnostics"]["final_inliers"])


def median_worker_cpu_ms(log_path, start, end):
    """Median worker CPU ms (the server's worker_cpu_ms: its localization's own CPU time) of the
    castle calls logged in log_path between two byte offsets."""
    with open(log_path, "rb") as f:
        f.seek(start)
        lines = f.read(end - start).decode(errors="replace").splitlines()
    values = [float(line.split(" worker_cpu_ms=")[1].split()[0]) for line in lines
              if "model=castle" in line and " worker_cpu_ms=" in line and "status=OK" in line]
    return statistics.median(values) if values else 0.0


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--build-dir", default=os.environ.get("CPFLOC_BUILD_DIR", os.path.join(SOURCE, "build")))
    parser.add_argument("--datasets", default=os.environ.get("CPFLOC_DATASETS",
                                                              os.path.join(SOURCE, "..", "shared", "datasets")))
    parser.add_argument("--work", default="")
    parser.add_argument("--quick", action="store_true", help="the CI version: castle + fountain, short load")
    parser.add_argument("--seconds", type=float, default=8, help="per benchmark run (full demo)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of each benchmark (full demo)")
    parser.add_argument("--report", default="", help="write the figures as JSON here")
    parser.add_argument("--haproxy-config", default=HAPROXY_CONFIG[0], help="another proxy configuration to try")
    args = parser.parse_args()
    HAPROXY_CONFIG[0] = os.path.abspath(args.haproxy_config)
    args.build_dir = os.path.abspath(args.build_dir)
    if shutil.which("haproxy") is None:
        skip_or_fail("haproxy is not installed (scripts/install_deps.sh installs it)")
    served = ["castle", "fountain"] if args.quick else ["castle", "fountain", "south_building"]
    for model in served:
        if not os.path.isdir(os.path.join(args.datasets, DATASETS[model])):
            skip_or_fail("dataset %s not found under %s" % (DATASETS[model], args.datasets))
    temporary = not args.work
    args.work = os.path.abspath(args.work or tempfile.mkdtemp(prefix="cpfloc-cluster-"))
    c = Cluster(args)
    c.served = served
    try:
        c.models = {model: c.build_model(model) for model in served}
        castle_repo = c.repository("castle-1", ["castle"])
        broken_repo = c.repository("castle-2", ["castle"], damaged=["castle"])
        small_repo = c.repository("fountain-south-1", served[1:])
        castle_1 = Replica("castle-1", c.server, castle_repo, c.work, 1).start()
        castle_2 = Replica("castle-2", c.server, broken_repo, c.work, 1).start()
        small = Replica("fountain-south-1", c.server, small_repo, c.work, 1).start()
        status, body = http_get(castle_2.metrics, "/readyz")
        if status != 503 or "model 'castle' is FAILED" not in body:
            fail("castle-2 with a damaged model: /readyz %d %s" % (status, body))
        proxy = Proxy(c.work, {
            "CPFLOC_CASTLE_1": castle_1.address, "CPFLOC_CASTLE_1_HEALTH_PORT": castle_1.health_port(),
            "CPFLOC_CASTLE_2": castle_2.address, "CPFLOC_CASTLE_2_HEALTH_PORT": castle_2.health_port(),
            "CPFLOC_FOUNTAIN_SOUTH_1": small.address, "CPFLOC_FOUNTAIN_SOUTH_1_HEALTH_PORT": small.health_port()})
        proxy.wait_for("shard_castle", "castle-1", "UP")
        proxy.wait_for("shard_fountain_south", "fountain-south-1", "UP")
        log("replicas castle-1 %s, castle-2 %s (not ready), fountain-south-1 %s; proxy %s" % (
            castle_1.address, castle_2.address, small.address, proxy.address))
        check_routing(c, proxy)
        check_localizing_floor(c, castle_1)

        # A replica that is not ready gets no traffic; once ready (new file + SIGHUP) it does.
        r = finish_load(c.load(proxy.address, "castle", 2, 2), "castle-2 not ready")
        if r["errors"] or castle_2.requests("castle"):
            fail("castle-2 (not ready) was sent requests: %s, load errors %s" % (castle_2.requests("castle"),
                                                                               r["errors_by_status"]))
        log("castle-2 not ready (/readyz 503): %d castle requests all answered by castle-1" % r["ok"])
        fixed = os.path.join(broken_repo, "castle", "1", "model.cpfm.new")
        shutil.copyfile(c.models["castle"], fixed)
        os.rename(fixed, os.path.join(broken_repo, "castle", "1", "model.cpfm"))
        castle_2.process.send_signal(signal.SIGHUP)
        proxy.wait_for("shard_castle", "castle-2", "UP")
        r = finish_load(c.load(proxy.address, "castle", 2, 2), "castle-2 ready")
        joined = castle_2.requests("castle").get("OK", 0)
        if r["errors"] or joined == 0:
            fail("castle-2 after SIGHUP: %d requests answered, load errors %s" % (joined, r["errors_by_status"]))
        log("castle-2 fixed (file renamed in, SIGHUP): ready, answered %d of %d castle requests" % (joined, r["ok"]))

        seconds = 10 if args.quick else 30
        kill_at, restart_at = (3, 6) if args.quick else (10, 15)
        before = {name: rep.requests("castle").get("OK", 0) for name, rep in (("castle-1", castle_1),
                                                                               ("castle-2", castle_2))}
        reports = kill_and_restart_under_load(c, proxy, castle_1, seconds, kill_at, restart_at)
        print_load_table(reports)
        after = {"castle-1": castle_1.requests("castle").get("OK", 0),
                 "castle-2": castle_2.requests("castle").get("OK", 0) - before["castle-2"]}
        log("castle answered per replica during the run: castle-1 %d since its restart (%d before the run), castle-2 %d" % (
            after["castle-1"], before["castle-1"], after["castle-2"]))
        proxy_calls = proxy.logged_calls()
        log("HAProxy: %d calls redispatched to another replica (connection refused by the dead castle-1 before "
            "its checks marked it DOWN), failed calls by status and flags: %s" % (
                proxy_calls["redispatched"], proxy_calls["failed_by_status"] or "none"))
        memory = {rep.name: rep.memory() for rep in (castle_1, castle_2, small)}
        for name, (rss, mapped) in memory.items():
            log("%s: RSS %.1f MiB, mapped model bytes %.1f MiB, constant %.1f MiB" % (
                name, rss / 2**20, mapped / 2**20, (rss - mapped) / 2**20))
        failed = sum(r["errors"] for r in reports.values())
        retries = sum(r["retries"] for r in reports.values())
        figures = {"kill_restart": {m: {k: r[k] for k in ("requests", "ok", "errors", "retries", "errors_by_status",
                                                            "throughput_rps")} | {"p50_ms": r["latency_ms"]["p50"],
                                                                                 "p99_ms": r["latency_ms"]["p99"]}
                                    for m, r in reports.items()},
                   "castle_1_answered_after_restart": after["castle-1"], "proxy_logged_calls": proxy_calls,
                   "memory": {name: {"rss_bytes": rss, "mapped_bytes": mapped} for name, (rss, mapped) in memory.items()}}
        if failed:
            fail("%d requests failed while castle-1 was killed and restarted (%d retries)" % (failed, retries))
        if after["castle-1"] == 0:
            fail("the restarted castle-1 got no request")
        log("kill and restart under load: 0 failed requests, %d retried attempts" % retries)

        if not args.quick:
            castle_1_log = os.path.join(c.work, "castle-1.log")
            sequential_log = [os.path.getsize(castle_1_log)]
            figures.update(overhead_and_scaling(c, proxy, castle_1.address, args.seconds, args.rounds,
                                                [castle_1.process.pid, castle_2.process.pid],
                                                sequential_done=lambda: sequential_log.append(
                                                    os.path.getsize(castle_1_log))))
            proxy.set_state("shard_castle", "castle-2", "ready")
            # The floor's work per request: the CPU time castle-1's worker spent on each castle
            # call of the sequential rounds (median), spent by the floor as CPU time too.
            work_ms = median_worker_cpu_ms(castle_1_log, *sequential_log)
            figures["floor_work_ms"] = work_ms
            figures.update(measure_floor(c, work_ms, castle_1, castle_2, args.seconds, args.rounds))
            figures.update(measure_floor(c, work_ms, castle_1, castle_2, args.seconds, args.rounds, localize=True))
            med = {k: statistics.median(v) for k, v in figures.items()
                   if isinstance(v, list) and not (v and isinstance(v[0], dict))}
            pairs = len(figures["proxy_overhead_ms"])
            print("proxy overhead (castle, sequential, p50 per query): direct %.2f ms, through HAProxy %.2f ms, "
                  "overhead %.2f ms (median of %d query x round pairs: %s)" % (
                      med["p50_direct_ms"], med["p50_proxy_ms"], med["proxy_overhead_ms"], pairs,
                      ", ".join("%.2f" % v for v in figures["proxy_overhead_ms"])))
            print("throughput through HAProxy, castle, 4 in flight: 1 replica %.1f req/s, 2 replicas %.1f req/s, "
                  "x%.2f (rounds %s)" % (med["rps_one_replica"], med["rps_two_replicas"], med["scaling"],
                                         ", ".join("%.2f" % v for v in figures["scaling"])))
            print("transport floor (replicas busy %.2f ms of CPU per request, same proxy and client): sequential p50 "
                  "direct %.2f ms, through HAProxy %.2f ms, overhead %.2f ms (pairs %s); 1 replica %.1f, "
                  "2 replicas %.1f req/s, x%.2f (rounds %s)" % (
                      work_ms, med["floor_p50_direct_ms"], med["floor_p50_proxy_ms"], med["floor_proxy_overhead_ms"],
                      ", ".join("%.2f" % v for v in figures["floor_proxy_overhead_ms"]), med["floor_rps_one_replica"],
                      med["floor_rps_two_replicas"], med["floor_scaling"],
                      ", ".join("%.2f" % v for v in figures["floor_scaling"])))
            print("localizing floor (transport_bench --localize: replicas that localize each request in castle "
                  "without cpfloc-server's request path): overhead %.2f ms; 1 replica %.1f, 2 replicas %.1f req/s, "
                  "x%.2f (rounds %s)" % (
                      med["lfloor_proxy_overhead_ms"], med["lfloor_rps_one_replica"], med["lfloor_rps_two_replicas"],
                      med["lfloor_scaling"], ", ".join("%.2f" % v for v in figures["lfloor_scaling"])))
            for label, key in (("cpfloc", ""), ("floor", "floor_"), ("localizing floor", "lfloor_")):
                for n in ("one_replica", "two_replicas"):
                    runs = figures[key + "cpu_ms_per_request_" + n]
                    parts = {part: statistics.median(run[part] for run in runs) for part in ("replicas", "proxy", "client")}
                    med[key + "cpu_ms_per_request_" + n] = parts
                    print("CPU per answered request, %s, %s: replicas %.2f ms, HAProxy %.2f ms, load client %.2f ms, "
                          "total %.2f ms (2 cores: at most %.0f req/s)" % (
                              label, n.replace("_", " "), parts["replicas"], parts["proxy"], parts["client"],
                              sum(parts.values()), 2000.0 / sum(parts.values())))
                # One replica is bound by its one worker (one core); two share both cores with the
                # proxy and the client: the most 2 replicas / 1 these CPU costs allow on 2 cores.
                one = med[key + "cpu_ms_per_request_one_replica"]["replicas"]
                two = sum(med[key + "cpu_ms_per_request_two_replicas"].values())
                med[key + "cpu_ceiling_scaling"] = min(2.0, 2.0 * one / two)
                print("CPU ceiling of 2 replicas / 1 on 2 cores, %s: x%.2f (2 x %.2f ms / %.2f ms)" % (
                    label, med[key + "cpu_ceiling_scaling"], one, two))
            figures["medians"] = med
        if args.report:
            with open(args.report, "w") as f:
                json.dump(figures, f, indent=2)
        for replica in (castle_1, castle_2, small):
            code = replica.stop()
            if code != 0:
                fail("replica %s exited %d after SIGTERM" % (replica.name, code))
    finally:
        stop_all()
        if temporary:
            shutil.rmtree(args.work, ignore_errors=True)
    print("PASS")


if __name__ == "__main__":
    main()
