#!/usr/bin/env python3
"""The Python client package (client/python, docs/CLIENT.md) against a real cpfloc-server child
process: the package is installed offline (pip install --target, stubs generated from our .proto
at build time), one castle query is localized from the query database and one from its image
(cpfloc.extract, OpenCV SIFT -> RootSIFT) and checked against the reference pose; a prior and a
stream (the server's stream prior) are used; then a server with bearer tokens (Client(token=))
and its admin plane on a Unix socket (raw stubs of the package's cpfloc.v1).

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
        code = server.poll()
        if code is None:  # still running without a port file: leave no server behind
            server.kill()
            server.wait()
        fail("the server did not start (exit code %s)" % code)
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
        import cpfloc
        keypoints, descriptors, intrinsics = request
        for token, what in ((None, "no token"), ("nope", "a wrong token")):
            with cpfloc.Client(address, model="castle", token=token) as client:
                try:
                    client.localize(keypoints, descriptors, intrinsics)
                    fail("%s was accepted" % what)
                except cpfloc.LocalizeError as error:
                    if error.code != grpc.StatusCode.UNAUTHENTICATED:
                        fail("%s gave %s" % (what, error))
        with cpfloc.Client(address, model="castle", token=read_token(token_file)) as client:
            pose = client.localize(keypoints, descriptors, intrinsics)
            if not pose.success:
                fail("not localized with a token: " + pose.failure_reason)
        with grpc.insecure_channel(address, options=options) as channel, \
                grpc.insecure_channel(admin_address) as admin_channel:
            stub = pb_grpc.LocalizationStub(channel)
            admin = pb_grpc.ModelAdminStub(admin_channel)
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
    parser.add_argument("--package", required=True, help="client/python")
    args = parser.parse_args()

    dataset = os.path.join(datasets_root(), "strecha_castle_p30")
    if not os.path.isdir(dataset):
        if os.environ.get("CI") == "true":
            fail("dataset strecha_castle_p30 missing under %s (required when CI=true)" % datasets_root())
        print("SKIP: dataset strecha_castle_p30 not found under %s" % datasets_root())
        sys.exit(SKIP)

    work = tempfile.mkdtemp(prefix="cpfloc-python-client-")
    # The package, installed offline as a user would (its build generates the stubs).
    site = os.path.join(work, "site")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
                    "--target", site, args.package], check=True,
                   env=dict(os.environ, CPFLOC_PROTO_DIR=args.proto_dir, PIP_DISABLE_PIP_VERSION_CHECK="1"))
    sys.path.insert(0, site)
    import numpy as np
    import cpfloc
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
        table = read_table(os.path.join(dataset, "queries", "queries_with_intrinsics.txt"))[name]
        intrinsics = cpfloc.Intrinsics(table[0], [float(v) for v in table[3:]], int(table[1]), int(table[2]))
        reference = [float(v) for v in read_table(os.path.join(dataset, "queries", "reference_poses.txt"))[name]]
        expected = centre_from_pose(*reference)
        xy, descriptors = load_query(dataset, name)
        keypoints = np.array(xy, dtype=np.float32).reshape(-1, 2)
        descriptors = np.frombuffer(descriptors, dtype=np.uint8).reshape(-1, 128)

        with cpfloc.Client(address, model="castle") as client:
            pose = client.localize(keypoints, descriptors, intrinsics, request_id="python-" + name,
                                   return_inliers=True)
            models = client.list_models()
            try:
                client.localize(keypoints, descriptors, intrinsics, model="atlantis")
                fail("an unknown model was accepted")
            except cpfloc.LocalizeError as error:
                if error.code != grpc.StatusCode.NOT_FOUND:
                    fail("an unknown model gave %s" % error)
            # A prior at the reference centre: the same pose, and the diagnostics say so.
            near = client.localize(keypoints, descriptors, intrinsics, prior=cpfloc.Prior(expected, 20.0))
            # From the image: OpenCV SIFT -> RootSIFT, as the C++ client extracts.
            image_keypoints, image_descriptors, size = cpfloc.extract(
                os.path.join(dataset, "queries", "images", name))
            if size != (intrinsics.width, intrinsics.height):
                fail("extract: image size %s, the list says %s" % (size, (intrinsics.width, intrinsics.height)))
            from_image = client.localize(image_keypoints, image_descriptors, intrinsics)
            # Frames on one stream: the second one gets the first one's pose as its prior.
            with client.stream() as stream:
                frames = [stream.localize(keypoints, descriptors, intrinsics, timestamp_s=10.0 + k)
                          for k in range(2)]
        with grpc.insecure_channel(address, options=[("grpc.max_send_message_length", 64 << 20)]) as channel:
            request = cpfloc.client.make_request("castle", keypoints, descriptors, intrinsics)
            mismatch = expect_code(lambda: pb_grpc.LocalizationStub(channel).Localize(
                request, timeout=20, metadata=routed("fountain")),
                grpc.StatusCode.INVALID_ARGUMENT, "a request routed as another model")
            if "x-cpfloc-model" not in mismatch:
                fail("the mismatch does not name the metadata: " + mismatch)

        if not pose.success:
            fail("not localized: " + pose.failure_reason)
        if pose.request_id != "python-" + name or pose.model != "castle":
            fail("echo mismatch: %s %s" % (pose.request_id, pose.model))
        if pose.num_inliers < 12 or len(pose.inlier_keypoint_indices) != pose.num_inliers:
            fail("%d inliers, %d indices" % (pose.num_inliers, len(pose.inlier_keypoint_indices)))
        centre = -pose.rotation_matrix.T @ pose.translation
        if np.linalg.norm(centre - pose.camera_center) > 1e-6:
            fail("camera_center %s is not -R^T t %s" % (pose.camera_center, centre))
        error_m = math.dist(pose.camera_center, expected)
        # The map's own uncertainty is a few centimetres (dataset README); 0.5 m is a gross check.
        if error_m > 0.5:
            fail("camera centre %.3f m from the reference" % error_m)
        if [m["name"] for m in models] != ["castle"]:
            fail("ListModels: %s" % models)
        if not (near.success and near.diagnostics.get("prior_used") and near.diagnostics.get("prior_images_kept", 0) > 0):
            fail("the prior at the reference centre: %s %s" % (near.failure_reason, near.diagnostics))
        if np.linalg.norm(near.camera_center - pose.camera_center) > 0.01:
            fail("with the prior the centre moved %.4f m" % np.linalg.norm(near.camera_center - pose.camera_center))
        if not from_image.success or math.dist(from_image.camera_center, expected) > 0.5:
            fail("from the image: %s, %.3f m" % (from_image.failure_reason, math.dist(from_image.camera_center, expected)))
        if not all(f.success for f in frames) or frames[0].diagnostics.get("prior_given") \
                or not frames[1].diagnostics.get("prior_from_stream"):
            fail("stream frames: %s" % [(f.success, f.diagnostics.get("prior_from_stream")) for f in frames])
        print("python client: %s localized with %d inliers, centre error %.3f m; from the image %.3f m "
              "(%d keypoints); prior kept %d images; stream frame 2 used frame 1's pose"
              % (name, pose.num_inliers, error_m, math.dist(from_image.camera_center, expected),
                 len(image_keypoints), near.diagnostics["prior_images_kept"]))
        stop_server(server)
        security_checks(args, work, model, pb, pb_grpc, (keypoints, descriptors, intrinsics))
    finally:
        stop_server(server)
        shutil.rmtree(work, ignore_errors=True)
    print("PASS")


if __name__ == "__main__":
    main()
