#!/usr/bin/env python3
"""A client in another language: Python stubs generated from proto/cpfloc/v1/localization.proto
at test time (python3 -m grpc_tools.protoc), a real cpfloc-server child process, and one castle
query localized over gRPC and checked against the dataset's reference pose; then a server with
bearer tokens and its admin plane on a Unix socket (read_token / bearer() are the token support
the Python client package will adopt).

Exit codes: 0 pass, 1 fail, 77 skipped (dataset missing and CI is not true)."""
import argparse
import hashlib
import math
import shutil
import os
import signal
import sqlite3
import struct
import subprocess
import sys
import tempfile
import time

import grpc

SKIP = 77


def datasets_root():
    if os.environ.get("CPFLOC_DATASETS"):
        return os.environ["CPFLOC_DATASETS"]
    source = os.environ.get("CPFLOC_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
    return os.path.join(source, "..", "shared", "datasets")


def fail(message):
    print("FAIL: " + message)
    sys.exit(1)


def load_query(dataset, name):
    """Keypoints (x, y) and RootSIFT descriptors of one query from query_features.db."""
    db = sqlite3.connect("file:%s?mode=ro" % os.path.join(dataset, "queries", "query_features.db"), uri=True)
    (image_id,) = db.execute("SELECT image_id FROM images WHERE name = ?", (name,)).fetchone()
    rows, cols, blob = db.execute(
        "SELECT rows, cols, data FROM keypoints WHERE image_id = ?", (image_id,)).fetchone()
    values = struct.unpack("<%df" % (rows * cols), blob)
    xy = []
    for i in range(rows):
        xy += [values[i * cols], values[i * cols + 1]]
    drows, dcols, descriptors = db.execute(
        "SELECT rows, cols, data FROM descriptors WHERE image_id = ?", (image_id,)).fetchone()
    if drows != rows or dcols != 128:
        fail("descriptors of %s are %dx%d for %d keypoints" % (name, drows, dcols, rows))
    return xy, bytes(descriptors)


def read_table(path):
    out = {}
    with open(path) as f:
        for line in f:
            parts = line.split()
            if parts and not parts[0].startswith("#"):
                out[parts[0]] = parts[1:]
    return out


def read_token(path):
    """The bearer token of a token file (its first line), as cpfloc-client --token-file reads it."""
    with open(path) as f:
        token = f.readline().strip()
    if not token or any(c.isspace() for c in token):
        fail("token file %s: the first line must be the token" % path)
    return token


def bearer(token):
    """gRPC call metadata for a server with --auth-tokens: pass as metadata=bearer(token)."""
    return (("authorization", "Bearer " + token),)


def routed(model, metadata=()):
    """Call metadata naming the request's model (x-cpfloc-model): a proxy routes the call by it to
    a replica serving that model, and the server refuses a request of another model. Send it with
    every Localization call: metadata=routed(request.model)."""
    return tuple(metadata) + (("x-cpfloc-model", model),)


def token_line(name, role, token):
    """A tokens-file line: the server stores only the token's SHA-256."""
    return "%s %s sha256:%s\n" % (name, role, hashlib.sha256(token.encode()).hexdigest())


def start_server(binary, args, port_file):
    """cpfloc-server with --port-file; returns (process, [grpc, metrics, admin] addresses)."""
    server = subprocess.Popen([binary] + args + ["--port-file", port_file])
    for _ in range(2000):
        if os.path.exists(port_file) or server.poll() is not None:
            break
        time.sleep(0.01)
    if not os.path.exists(port_file):
        fail("the server did not start (exit code %s)" % server.poll())
    with open(port_file) as f:
        lines = [line.rstrip("\n") for line in f]
    return server, (lines + ["", "", ""])[:3]


def stop_server(server):
    if server.poll() is None:
        server.send_signal(signal.SIGTERM)
        try:
            code = server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()
            fail("the server did not stop on SIGTERM")
        if code != 0:
            fail("the server exited with %d after SIGTERM" % code)


def expect_code(call, code, what):
    try:
        call()
    except grpc.RpcError as error:
        if error.code() != code:
            fail("%s gave %s (%s), expected %s" % (what, error.code(), error.details(), code))
        return error.details()
    fail("%s was accepted, expected %s" % (what, code))


def security_checks(args, work, model, pb, pb_grpc, request):
    """Tokens on the public port, the admin plane on a 0600 Unix socket, paths confined."""
    tokens = os.path.join(work, "tokens")
    with open(tokens, "w") as f:
        f.write(token_line("python-fleet", "localize", "py-fleet-secret"))
        f.write(token_line("python-ops", "admin", "py-ops-secret"))
    os.chmod(tokens, 0o600)
    token_file = os.path.join(work, "fleet.token")
    with open(token_file, "w") as f:
        f.write("py-fleet-secret\n")
    socket_path = os.path.join(work, "admin.sock")
    server, (address, _, admin_address) = start_server(
        args.server, ["--listen", "127.0.0.1:0", "--model", "castle=" + model, "--auth-tokens", tokens,
                      "--admin-listen", "unix:" + socket_path, "--admin-allowed-root", work],
        os.path.join(work, "secure-ports.txt"))
    try:
        if admin_address != "unix:" + socket_path:
            fail("port file line 3 is %r" % admin_address)
        if os.stat(socket_path).st_mode & 0o777 != 0o600:
            fail("admin socket mode %o" % (os.stat(socket_path).st_mode & 0o777))
        options = [("grpc.max_send_message_length", 64 << 20)]
        with grpc.insecure_channel(address, options=options) as channel, \
                grpc.insecure_channel(admin_address) as admin_channel:
            stub = pb_grpc.LocalizationStub(channel)
            admin = pb_grpc.ModelAdminStub(admin_channel)
            expect_code(lambda: stub.Localize(request, timeout=20, metadata=routed("castle")),
                        grpc.StatusCode.UNAUTHENTICATED, "no token")
            expect_code(lambda: stub.Localize(request, timeout=20, metadata=routed("castle", bearer("nope"))),
                        grpc.StatusCode.UNAUTHENTICATED, "a wrong token")
            response = stub.Localize(request, timeout=20,
                                     metadata=routed("castle", bearer(read_token(token_file))))
            if not response.success:
                fail("not localized with a token: " + response.failure_reason)
            listed = stub.ListModels(pb.ListModelsRequest(), timeout=5, metadata=bearer("py-fleet-secret"))
            if [m.path for m in listed.models] != [""]:
                fail("a localize token sees paths: %s" % [m.path for m in listed.models])
            expect_code(lambda: pb_grpc.ModelAdminStub(channel).UnloadModel(
                pb.UnloadModelRequest(name="castle"), timeout=5, metadata=bearer("py-ops-secret")),
                grpc.StatusCode.UNIMPLEMENTED, "ModelAdmin on the public port")
            expect_code(lambda: admin.ListModels(pb.ListModelsRequest(), timeout=5, metadata=bearer("py-fleet-secret")),
                        grpc.StatusCode.PERMISSION_DENIED, "a localize token on the admin socket")
            admin_list = admin.ListModels(pb.ListModelsRequest(), timeout=5, metadata=bearer("py-ops-secret"))
            if [m.path for m in admin_list.models] != [model]:
                fail("admin ListModels paths: %s" % [m.path for m in admin_list.models])
            denied = expect_code(lambda: admin.LoadModel(pb.LoadModelRequest(name="x", path="/etc/hostname"),
                                                         timeout=5, metadata=bearer("py-ops-secret")),
                                 grpc.StatusCode.PERMISSION_DENIED, "a path outside the roots")
            missing = expect_code(lambda: admin.LoadModel(pb.LoadModelRequest(name="x", path="/etc/no-such-cpfloc"),
                                                          timeout=5, metadata=bearer("py-ops-secret")),
                                  grpc.StatusCode.PERMISSION_DENIED, "a missing path outside the roots")
            if denied.replace("/etc/hostname", "") != missing.replace("/etc/no-such-cpfloc", ""):
                fail("outside paths are told apart: %r vs %r" % (denied, missing))
            loaded = admin.LoadModel(pb.LoadModelRequest(name="copy", path=model, version="3"), timeout=30,
                                     metadata=bearer("py-ops-secret"))
            if loaded.state != pb.MODEL_STATE_READY or loaded.version != "3":
                fail("LoadModel over the socket: %s" % loaded)
        print("python client: tokens, roles and the admin socket behave")
    finally:
        stop_server(server)


def centre_from_pose(qw, qx, qy, qz, tx, ty, tz):
    """-R^T t for cam_from_world (q, t)."""
    r = [[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
         [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
         [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]]
    t = [tx, ty, tz]
    return [-sum(r[j][i] * t[j] for j in range(3)) for i in range(3)]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--server", required=True)
    parser.add_argument("--cpfloc", required=True)
    parser.add_argument("--proto-dir", required=True)
    args = parser.parse_args()

    dataset = os.path.join(datasets_root(), "strecha_castle_p30")
    if not os.path.isdir(dataset):
        if os.environ.get("CI") == "true":
            fail("dataset strecha_castle_p30 missing under %s (required when CI=true)" % datasets_root())
        print("SKIP: dataset strecha_castle_p30 not found under %s" % datasets_root())
        sys.exit(SKIP)

    work = tempfile.mkdtemp(prefix="cpfloc-python-client-")
    # Stubs from our .proto.
    import grpc_tools
    well_known = os.path.join(os.path.dirname(grpc_tools.__file__), "_proto")
    subprocess.run([sys.executable, "-m", "grpc_tools.protoc", "-I", args.proto_dir, "-I", well_known,
                    "--python_out=" + work, "--grpc_python_out=" + work,
                    os.path.join(args.proto_dir, "cpfloc", "v1", "localization.proto")], check=True)
    sys.path.insert(0, work)
    from cpfloc.v1 import localization_pb2 as pb
    from cpfloc.v1 import localization_pb2_grpc as pb_grpc

    model = os.path.join(work, "castle.cpfm")
    subprocess.run([args.cpfloc, "build", "--sparse", os.path.join(dataset, "map"),
                    "--database", os.path.join(dataset, "map", "database.db"), "--out", model],
                   check=True, stdout=subprocess.DEVNULL)
    server, (address, _, _) = start_server(args.server, ["--listen", "127.0.0.1:0", "--model", "castle=" + model],
                                           os.path.join(work, "ports.txt"))
    try:

        name = "0002.jpg"
        intrinsics = read_table(os.path.join(dataset, "queries", "queries_with_intrinsics.txt"))[name]
        reference = [float(v) for v in read_table(os.path.join(dataset, "queries", "reference_poses.txt"))[name]]
        xy, descriptors = load_query(dataset, name)

        request = pb.LocalizeRequest(
            model="castle", image_width=int(intrinsics[1]), image_height=int(intrinsics[2]),
            intrinsics=pb.Intrinsics(model=intrinsics[0], params=[float(v) for v in intrinsics[3:]]),
            keypoints_f32=struct.pack("<%df" % len(xy), *xy), descriptors=descriptors,
            request_id="python-" + name, return_inliers=True)
        with grpc.insecure_channel(address, options=[("grpc.max_send_message_length", 64 << 20)]) as channel:
            stub = pb_grpc.LocalizationStub(channel)
            response = stub.Localize(request, timeout=20, metadata=routed(request.model))
            models = stub.ListModels(pb.ListModelsRequest(), timeout=5)
            expect_code(lambda: stub.Localize(pb.LocalizeRequest(model="atlantis"), timeout=5,
                                              metadata=routed("atlantis")),
                        grpc.StatusCode.NOT_FOUND, "an unknown model")
            mismatch = expect_code(lambda: stub.Localize(request, timeout=20, metadata=routed("fountain")),
                                   grpc.StatusCode.INVALID_ARGUMENT, "a request routed as another model")
            if "x-cpfloc-model" not in mismatch:
                fail("the mismatch does not name the metadata: " + mismatch)

        if not response.success:
            fail("not localized: " + response.failure_reason)
        if response.request_id != request.request_id or response.model != "castle":
            fail("echo mismatch: %s %s" % (response.request_id, response.model))
        if response.num_inliers < 12 or len(response.inlier_keypoint_indices) != response.num_inliers:
            fail("%d inliers, %d indices" % (response.num_inliers, len(response.inlier_keypoint_indices)))
        q, t = response.cam_from_world_rotation, response.cam_from_world_translation
        centre = centre_from_pose(q.w, q.x, q.y, q.z, t.x, t.y, t.z)
        expected = centre_from_pose(*reference)
        error_m = math.dist(centre, expected)
        # The map's own uncertainty is a few centimetres (dataset README); 0.5 m is a gross check.
        if error_m > 0.5:
            fail("camera centre %.3f m from the reference" % error_m)
        if [m.name for m in models.models] != ["castle"]:
            fail("ListModels: %s" % [m.name for m in models.models])
        print("python client: %s localized with %d inliers, centre error %.3f m, server %.1f ms"
              % (name, response.num_inliers, error_m, response.timings.total_ms))
        stop_server(server)
        security_checks(args, work, model, pb, pb_grpc, request)
    finally:
        stop_server(server)
        shutil.rmtree(work, ignore_errors=True)
    print("PASS")


if __name__ == "__main__":
    main()
