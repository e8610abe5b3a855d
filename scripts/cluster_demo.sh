#!/usr/bin/env bash
# A cpfloc cluster on this machine (issue 14): 3 cpfloc-server replicas in 2 shards (castle on
# two, fountain + south_building on one), HAProxy in front (deploy/haproxy/haproxy.cfg), all on
# 127.0.0.1. Builds the models from ../shared/datasets, checks routing (and the proxy's own
# NOT_FOUND / INVALID_ARGUMENT), keeps a not-ready replica out of rotation, runs
# `cpfloc-client load` on every model while one castle replica is SIGKILLed and restarted
# (per-model requests, failures by status, retries, p50 / p99), then measures the proxy overhead
# and the throughput of 2 castle replicas vs 1 beside the transport floor. Stops everything it
# started. The logic is scripts/cluster_demo.py (ctest runs its --quick version).
# Usage: bash scripts/cluster_demo.sh [SECONDS_PER_RUN] [ROUNDS]   (build folder: CPFLOC_BUILD_DIR)
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${CPFLOC_BUILD_DIR:-build}
for binary in src/tools/cpfloc server/cpfloc-server client/cpfloc-client bench/server/transport_bench; do
  [ -x "$build_dir/$binary" ] || { echo "cluster_demo: $build_dir/$binary missing; run scripts/build.sh" >&2; exit 1; }
done
command -v haproxy > /dev/null || { echo "cluster_demo: haproxy missing; run scripts/install_deps.sh" >&2; exit 1; }
work=${CPFLOC_CLUSTER_DIR:-out/cluster}
mkdir -p "$work"
# Debian's python3-grpcio is in /usr/bin/python3's path (used for the metadata checks).
python=python3
[ -x /usr/bin/python3 ] && python=/usr/bin/python3
exec "$python" scripts/cluster_demo.py --build-dir "$build_dir" --work "$work" \
  --seconds "${1:-8}" --rounds "${2:-3}" --report "$work/report.json"
