#!/usr/bin/env bash
# Installs the Debian 12 packages cpfloc needs, if any is missing. Run as root.
set -euo pipefail
packages=(
  build-essential cmake pkg-config sqlite3 openssl
  libeigen3-dev libopencv-dev libboost-dev libspdlog-dev libsqlite3-dev libcli11-dev
  nlohmann-json3-dev libyaml-cpp-dev libopengv-dev
  libprotobuf-dev protobuf-compiler libgrpc++-dev protobuf-compiler-grpc libssl-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  python3-grpcio python3-grpc-tools python3-protobuf
  python3-numpy python3-opencv python3-setuptools python3-pip  # the Python client package (client/python)
  haproxy  # the gRPC proxy of deploy/haproxy (deploy_tests.haproxy_cluster, scripts/cluster_demo.sh)
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#packages[@]} packages present"
  exit 0
fi
echo "install_deps: installing ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  echo "install_deps: missing packages and not root; run as root: apt-get install ${missing[*]}" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y --no-install-recommends "${missing[@]}"
