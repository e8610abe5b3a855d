"""A PEP 517 build backend for the cpfloc client that needs no download (no setuptools from
PyPI in an isolated build environment): it copies the package, generates the gRPC stubs from
the repository's .proto and zips a wheel.

Stub generation: protoc + grpc_python_plugin when both are on PATH, else
`python3 -m grpc_tools.protoc` run by an interpreter outside pip's isolated environment.
The .proto is found at $CPFLOC_PROTO_DIR, else ../../proto relative to this package."""
import base64
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile

NAME = "cpfloc"
VERSION = "0.1.0"
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROTO_FILE = os.path.join("cpfloc", "v1", "localization.proto")
REQUIRES = ["grpcio", "protobuf", "numpy"]


def _proto_dir():
    candidates = [os.environ.get("CPFLOC_PROTO_DIR"), os.path.join(HERE, "..", "..", "proto"),
                  os.path.join(HERE, "proto")]  # a checkout, then an sdist
    for candidate in candidates:
        if candidate and os.path.isfile(os.path.join(candidate, PROTO_FILE)):
            return os.path.abspath(candidate)
    raise RuntimeError("cpfloc: cannot find %s (set CPFLOC_PROTO_DIR to the repository's proto/ folder)"
                       % PROTO_FILE)


def _generate_stubs(out_dir):
    proto_dir = _proto_dir()
    protoc, plugin = shutil.which("protoc"), shutil.which("grpc_python_plugin")
    if protoc and plugin:
        command = [protoc, "-I", proto_dir, "--python_out", out_dir, "--grpc_python_out", out_dir,
                   "--plugin=protoc-gen-grpc_python=" + plugin, PROTO_FILE]
        env = None
    else:
        # grpc_tools lives in the system site-packages, which pip's isolated build hides.
        python = shutil.which("python3", path="/usr/bin") or sys.executable
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONNOUSERSITE", "PYTHONHOME")}
        code = ("import os, sys, grpc_tools, grpc_tools.protoc as p; "
                "sys.exit(p.main(['protoc', '-I', sys.argv[1], '-I', "
                "os.path.join(os.path.dirname(grpc_tools.__file__), '_proto'), "
                "'--python_out', sys.argv[2], '--grpc_python_out', sys.argv[2], sys.argv[3]]))")
        command = [python, "-c", code, proto_dir, out_dir, PROTO_FILE]
    result = subprocess.run(command, env=env, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError("cpfloc: generating the gRPC stubs failed (%s): %s" % (" ".join(command), result.stderr))
    for package in ("cpfloc", os.path.join("cpfloc", "v1")):
        init = os.path.join(out_dir, package, "__init__.py")
        if not os.path.exists(init):
            open(init, "w").close()


def _stage(root):
    shutil.copytree(os.path.join(HERE, "cpfloc"), os.path.join(root, "cpfloc"),
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "v1"))
    _generate_stubs(root)


def _metadata():
    lines = ["Metadata-Version: 2.1", "Name: " + NAME, "Version: " + VERSION,
             "Summary: Client of cpfloc-server (6-DoF image localization)", "Requires-Python: >=3.9"]
    lines += ["Requires-Dist: " + r for r in REQUIRES]
    lines += ['Provides-Extra: extract', 'Requires-Dist: opencv-python; extra == "extract"']
    return "\n".join(lines) + "\n"


def _record_line(path, data):
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return "%s,sha256=%s,%d" % (path, digest, len(data))


def _write_wheel(wheel_directory, root, editable_path=None):
    dist_info = "%s-%s.dist-info" % (NAME, VERSION)
    wheel_name = "%s-%s-py3-none-any.whl" % (NAME, VERSION)
    records = []
    with zipfile.ZipFile(os.path.join(wheel_directory, wheel_name), "w", zipfile.ZIP_DEFLATED) as wheel:
        def add(path, data):
            wheel.writestr(path, data)
            records.append(_record_line(path, data))
        if editable_path is not None:
            add(NAME + ".pth", (editable_path + "\n").encode())
        else:
            for folder, _, files in os.walk(root):
                for name in sorted(files):
                    full = os.path.join(folder, name)
                    with open(full, "rb") as f:
                        add(os.path.relpath(full, root).replace(os.sep, "/"), f.read())
        add(dist_info + "/METADATA", _metadata().encode())
        add(dist_info + "/WHEEL", b"Wheel-Version: 1.0\nGenerator: cpfloc_build\nRoot-Is-Purelib: true\nTag: py3-none-any\n")
        records.append(dist_info + "/RECORD,,")
        wheel.writestr(dist_info + "/RECORD", "\n".join(records) + "\n")
    return wheel_name


def get_requires_for_build_wheel(config_settings=None):
    return []


def get_requires_for_build_sdist(config_settings=None):
    return []


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    with tempfile.TemporaryDirectory() as root:
        _stage(root)
        return _write_wheel(wheel_directory, root)


def build_sdist(sdist_directory, config_settings=None):
    import tarfile
    base = "%s-%s" % (NAME, VERSION)
    path = os.path.join(sdist_directory, base + ".tar.gz")
    with tarfile.open(path, "w:gz") as tar:
        for item in ("pyproject.toml", "_build", "cpfloc"):
            tar.add(os.path.join(HERE, item), arcname=base + "/" + item,
                    filter=lambda t: None if "__pycache__" in t.name else t)
        tar.add(os.path.join(_proto_dir(), PROTO_FILE), arcname=base + "/proto/" + PROTO_FILE)
    return base + ".tar.gz"
