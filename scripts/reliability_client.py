#!/usr/bin/env python3
"""gRPC helper of scripts/soak.sh and scripts/attack.sh: admin calls, admin churn and
deliberately bad requests against a cpfloc-server on loopback. Every loop is bounded by a time
or a count. Output is one JSON object on stdout.

  reliability_client.py churn  --admin ADDR --name N --path P --seconds S [--interval I] [--actions reload,unload,load]
  reliability_client.py bad    --server ADDR --dataset D --seconds S [--rate R]
  reliability_client.py admin  --admin ADDR (reload|unload|load) NAME [PATH]
  reliability_client.py probe  --server ADDR --dataset D --model M [--count N]

--admin is the address that serves cpfloc.v1.ModelAdmin: today the public port; with a
separate admin listener (--admin-listen) give that address. Loopback addresses only."""
import argparse
import collections
import json
import os
import random
import sqlite3
import struct
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
PROTO_DIR = os.path.join(HERE, "..", "proto")


def loopback_only(address):
    host = address.rsplit(":", 1)[0].strip("[]")
    if not (host.startswith("127.") or host in ("localhost", "::1")):
        sys.exit("reliability_client.py: %s is not a loopback address; refusing" % address)
    return address


def stubs():
    """Generates the Python stubs of our .proto once per run; returns (grpc, pb, pb_grpc)."""
    import grpc_tools
    work = tempfile.mkdtemp(prefix="cpfloc-reliability-")
    well_known = os.path.join(os.path.dirname(grpc_tools.__file__), "_proto")
    subprocess.run([sys.executable, "-m", "grpc_tools.protoc", "-I", PROTO_DIR, "-I", well_known,
                    "--python_out=" + work, "--grpc_python_out=" + work,
                    os.path.join(PROTO_DIR, "cpfloc", "v1", "localization.proto")], check=True)
    sys.path.insert(0, work)
    import grpc
    from cpfloc.v1 import localization_pb2 as pb
    from cpfloc.v1 import localization_pb2_grpc as pb_grpc
    return grpc, pb, pb_grpc


def load_query(dataset, pb, name="0002.jpg", model="castle"):
    """A castle query as the client sends it (keypoints as float32 bytes)."""
    db = sqlite3.connect("file:%s?mode=ro" % os.path.join(dataset, "queries", "query_features.db"), uri=True)
    (image_id,) = db.execute("SELECT image_id FROM images WHERE name = ?", (name,)).fetchone()
    rows, cols, blob = db.execute("SELECT rows, cols, data FROM keypoints WHERE image_id = ?", (image_id,)).fetchone()
    values = struct.unpack("<%df" % (rows * cols), blob)
    xy = []
    for i in range(rows):
        xy += [values[i * cols], values[i * cols + 1]]
    (descriptors,) = db.execute("SELECT data FROM descriptors WHERE image_id = ?", (image_id,)).fetchone()
    intrinsics = None
    with open(os.path.join(dataset, "queries", "queries_with_intrinsics.txt")) as f:
        for line in f:
            parts = line.split()
            if parts and parts[0] == name:
                intrinsics = parts[1:]
    return pb.LocalizeRequest(
        model=model, image_width=int(intrinsics[1]), image_height=int(intrinsics[2]),
        intrinsics=pb.Intrinsics(model=intrinsics[0], params=[float(v) for v in intrinsics[3:]]),
        keypoints_f32=struct.pack("<%df" % len(xy), *xy), descriptors=bytes(descriptors))


def code_name(error):
    return error.code().name if hasattr(error, "code") else type(error).__name__


def cmd_admin(args):
    grpc, pb, pb_grpc = stubs()
    channel = grpc.insecure_channel(loopback_only(args.admin))
    admin = pb_grpc.ModelAdminStub(channel)
    try:
        if args.action == "reload":
            admin.ReloadModel(pb.ReloadModelRequest(name=args.name, path=args.path or ""), timeout=120)
        elif args.action == "unload":
            admin.UnloadModel(pb.UnloadModelRequest(name=args.name), timeout=120)
        else:
            admin.LoadModel(pb.LoadModelRequest(name=args.name, path=args.path), timeout=120)
        print(json.dumps({"status": "OK"}))
    except grpc.RpcError as e:
        print(json.dumps({"status": code_name(e), "message": e.details()}))
        return 1
    return 0


def cmd_churn(args):
    """Unload / load / reload cycles on one model name for --seconds."""
    grpc, pb, pb_grpc = stubs()
    admin = pb_grpc.ModelAdminStub(grpc.insecure_channel(loopback_only(args.admin)))
    counts = collections.Counter()
    end = time.time() + args.seconds
    step = 0
    actions = args.actions.split(",")
    while time.time() < end:
        action = actions[step % len(actions)]
        step += 1
        try:
            if action == "reload":
                admin.ReloadModel(pb.ReloadModelRequest(name=args.name, path=args.path), timeout=120)
            elif action == "unload":
                admin.UnloadModel(pb.UnloadModelRequest(name=args.name), timeout=120)
            else:
                admin.LoadModel(pb.LoadModelRequest(name=args.name, path=args.path), timeout=120)
            counts[action + " OK"] += 1
        except grpc.RpcError as e:
            counts[action + " " + code_name(e)] += 1
        time.sleep(args.interval)
    print(json.dumps({"churn": dict(counts)}))
    return 0


def bad_requests(pb, good):
    """(kind, expected status, bytes) of requests that must be refused, never crash the server."""
    def mutated(change):
        r = pb.LocalizeRequest()
        r.CopyFrom(good)
        change(r)
        return r.SerializeToString()

    def distortion(value):
        def change(r):
            r.intrinsics.params[3] = value
        return change

    out = [
        ("garbage bytes", "INVALID_ARGUMENT", b"\x0a\xff\xff\xff\x0f" + os.urandom(64)),
        ("random bytes", "INVALID_ARGUMENT", bytes([0x0a, 0x80]) + os.urandom(200)),
        ("zero width", "INVALID_ARGUMENT", mutated(lambda r: setattr(r, "image_width", 0))),
        ("NaN keypoint", "INVALID_ARGUMENT",
         mutated(lambda r: setattr(r, "keypoints_f32", struct.pack("<f", float("nan")) + r.keypoints_f32[4:]))),
        ("k = 1e10", "INVALID_ARGUMENT", mutated(distortion(1e10))),
        ("k = -1e6", "INVALID_ARGUMENT", mutated(distortion(-1e6))),
        ("k = 1e300", "INVALID_ARGUMENT", mutated(distortion(1e300))),
        ("unknown camera model", "INVALID_ARGUMENT", mutated(lambda r: setattr(r.intrinsics, "model", "FISHEYE"))),
        ("descriptor count", "INVALID_ARGUMENT", mutated(lambda r: setattr(r, "descriptors", r.descriptors[:-128]))),
        ("unknown model", "NOT_FOUND", mutated(lambda r: setattr(r, "model", "no-such-model"))),
        ("empty model name", "INVALID_ARGUMENT", mutated(lambda r: setattr(r, "model", ""))),
    ]
    return out


def cmd_bad(args):
    """Bad unary requests and bad stream frames, mixed, for --seconds at about --rate per second."""
    grpc, pb, pb_grpc = stubs()
    good = load_query(args.dataset, pb, model=args.model)
    cases = bad_requests(pb, good)
    channel = grpc.insecure_channel(loopback_only(args.server), options=[("grpc.max_send_message_length", 64 << 20)])
    unary = channel.unary_unary("/cpfloc.v1.Localization/Localize")
    stream = channel.stream_stream("/cpfloc.v1.Localization/LocalizeStream")
    counts = collections.Counter()
    unexpected = collections.Counter()
    end = time.time() + args.seconds
    i = 0
    while time.time() < end:
        kind, expected, data = cases[i % len(cases)]
        i += 1
        as_stream = (i // len(cases)) % 2 == 1
        try:
            if as_stream:
                # A good frame, then the bad one: the stream must end with the bad frame's status.
                list(stream(iter([good.SerializeToString(), data]), timeout=30))
                got = "OK"
            else:
                unary(data, timeout=30)
                got = "OK"
        except grpc.RpcError as e:
            got = code_name(e)
        counts[got] += 1
        # The server's queue may be full under the soak's load: a retryable refusal is expected.
        if got != expected and got != "RESOURCE_EXHAUSTED":
            unexpected["%s (%s): %s" % (kind, "stream" if as_stream else "unary", got)] += 1
        time.sleep(1.0 / args.rate)
    print(json.dumps({"bad_requests": sum(counts.values()), "by_status": dict(counts),
                      "unexpected": dict(unexpected)}))
    return 0 if not unexpected else 1


def cmd_probe(args):
    """--count good requests; statuses counted."""
    grpc, pb, pb_grpc = stubs()
    good = load_query(args.dataset, pb, model=args.model)
    stub = pb_grpc.LocalizationStub(grpc.insecure_channel(loopback_only(args.server)))
    counts = collections.Counter()
    for _ in range(args.count):
        try:
            stub.Localize(good, timeout=30)
            counts["OK"] += 1
        except grpc.RpcError as e:
            counts[code_name(e)] += 1
    print(json.dumps({"probe": dict(counts)}))
    return 0


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    a = sub.add_parser("admin")
    a.add_argument("--admin", required=True)
    a.add_argument("action", choices=["reload", "unload", "load"])
    a.add_argument("name")
    a.add_argument("path", nargs="?")
    c = sub.add_parser("churn")
    c.add_argument("--admin", required=True)
    c.add_argument("--name", required=True)
    c.add_argument("--path", required=True)
    c.add_argument("--seconds", type=float, required=True)
    c.add_argument("--interval", type=float, default=0.5)
    c.add_argument("--actions", default="reload,unload,load", help="comma list cycled through")
    b = sub.add_parser("bad")
    b.add_argument("--server", required=True)
    b.add_argument("--dataset", required=True)
    b.add_argument("--model", default="castle")
    b.add_argument("--seconds", type=float, required=True)
    b.add_argument("--rate", type=float, default=5.0)
    p = sub.add_parser("probe")
    p.add_argument("--server", required=True)
    p.add_argument("--dataset", required=True)
    p.add_argument("--model", default="castle")
    p.add_argument("--count", type=int, default=10)
    args = parser.parse_args()
    random.seed(13)
    return {"admin": cmd_admin, "churn": cmd_churn, "bad": cmd_bad, "probe": cmd_probe}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
