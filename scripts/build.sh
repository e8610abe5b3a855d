#!/usr/bin/env bash
# Configures and builds cpfloc (Release) into ${CPFLOC_BUILD_DIR:-build}.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${CPFLOC_BUILD_DIR:-build}
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release
cmake --build "$build_dir" -j"${CPFLOC_JOBS:-2}"
