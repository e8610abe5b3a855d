#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds, runs ctest; then the same suite built
# with AddressSanitizer + UndefinedBehaviorSanitizer (scripts/sanitize.sh; any finding fails).
# CPFLOC_SKIP_SANITIZERS=1 skips the second pass (docs/RELIABILITY.md: what it costs, what runs
# only by hand: ThreadSanitizer, fuzzing, the soak, the attack table).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
build_dir=${CPFLOC_BUILD_DIR:-build}
ctest --test-dir "$build_dir" --output-on-failure -j2 --timeout 600
# Under ASan + UBSan in CI: the suites that parse outside input (COLMAP files, query lists,
# pose files, SQLite, model validation) and the fuzz regressions; they need only the small
# libraries, so the pass costs minutes. The service and the numeric suites (server, client,
# tools, geometry, pipeline, ...) need an instrumented build of everything: by hand
# (scripts/sanitize.sh address,undefined), to keep CI within its budget (docs/RELIABILITY.md).
if [ "${CPFLOC_SKIP_SANITIZERS:-0}" != 1 ]; then
  suites="util_tests colmap_tests model_tests"
  for replay in tests/fuzz/regressions/*/; do
    [ -d "$replay" ] && suites="$suites $(basename "$replay")_replay"
  done
  CPFLOC_SANITIZE_SUITES=${CPFLOC_SANITIZE_SUITES:-$suites} \
    CPFLOC_BUILD_DIR=${CPFLOC_SANITIZE_BUILD_DIR:-build-address-undefined} bash scripts/sanitize.sh address,undefined
fi
