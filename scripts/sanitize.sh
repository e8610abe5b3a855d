#!/usr/bin/env bash
# Builds the tests with sanitizers and runs them:
#   scripts/sanitize.sh address|undefined|thread|address,undefined [ctest args...]
# address / undefined / address,undefined: the whole suite. CPFLOC_SANITIZE_SUITES=LIST (test
# executables, e.g. "server_tests client_tests") builds and runs only those: CI runs the input
# and service suites this way (scripts/test.sh). thread: the concurrent parts only (the
# server and client suites, and the pipeline tests that localize on several threads, "*Threads*"),
# run against instrumented builds of Debian's gRPC and Abseil (scripts/build_tsan_deps.sh, built
# once into $CPFLOC_TSAN_DEPS, default ~/.cache/cpfloc/tsan-deps: about 16 min here) so that
# ThreadSanitizer sees their synchronisation; tests/sanitizers/tsan.supp says what remains.
# Build directory: build-<sanitizers> (override with CPFLOC_BUILD_DIR). Any finding fails.
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:?usage: scripts/sanitize.sh address|undefined|thread|address,undefined [ctest args...]}
shift
case "$mode" in
  address|undefined|thread|address,undefined|undefined,address) ;;
  *) echo "sanitize.sh: unknown sanitizer '$mode' (address, undefined, thread, address,undefined)" >&2; exit 2 ;;
esac
build_dir=${CPFLOC_BUILD_DIR:-build-${mode/,/-}}
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCPFLOC_SANITIZE="$mode" \
  -DCPFLOC_BUILD_BENCHMARKS=OFF "${launcher[@]}"
suites=(${CPFLOC_SANITIZE_SUITES:-})
thread_default=no
if [ "$mode" = thread ] && [ ${#suites[@]} -eq 0 ]; then
  suites=(server_tests client_tests pipeline_tests)
  thread_default=yes
fi
if [ ${#suites[@]} -gt 0 ]; then
  cmake --build "$build_dir" -j"${CPFLOC_JOBS:-2}" --target "${suites[@]}"
else
  cmake --build "$build_dir" -j"${CPFLOC_JOBS:-2}"
fi

# Findings abort the test process; leaks are findings too (LeakSanitizer comes with ASan).
export ASAN_OPTIONS="abort_on_error=1:detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export LSAN_OPTIONS="suppressions=$PWD/tests/sanitizers/lsan.supp${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/sanitizers/tsan.supp${TSAN_OPTIONS:+:$TSAN_OPTIONS}"
if [ "$mode" = thread ]; then
  tsan_deps=${CPFLOC_TSAN_DEPS:-$HOME/.cache/cpfloc/tsan-deps}
  scripts/build_tsan_deps.sh "$tsan_deps"
  export LD_LIBRARY_PATH="$tsan_deps/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  # The swap must take: a test that loads Debian's uninstrumented gRPC reports false races.
  probe="$build_dir/tests/server/server_tests"
  [ -x "$probe" ] || probe=$(find "$build_dir/tests" -name '*_tests' -type f -perm -u+x -print -quit)
  libraries=$(ldd "$probe")  # (not piped into grep -q: with pipefail, ldd's SIGPIPE would fail it)
  if ! grep -q "libgrpc.so.* => $tsan_deps/lib/" <<<"$libraries"; then
    echo "sanitize.sh: $probe does not load libgrpc from $tsan_deps/lib:" >&2
    grep -E 'libgrpc|libabsl_synchronization' <<<"$libraries" >&2
    exit 1
  fi
fi
filter=()
if [ ${#suites[@]} -gt 0 ]; then
  names=()
  for suite in "${suites[@]}"; do
    case "$suite" in *_replay) names+=(fuzz_regressions) ;; *) names+=("$suite") ;; esac
  done
  filter=(-R "^($(IFS='|'; echo "${names[*]}"))\.")
  # The pipeline suite's accuracy tests are single-threaded (and take an hour under TSan): only
  # its multi-threaded ones.
  [ "$thread_default" = yes ] && filter=(-R '^(server_tests|client_tests)\.|^pipeline_tests\..*Threads')
fi
if [ "$mode" = thread ]; then
  # The Python client test runs an uninstrumented interpreter whose grpc module links libgrpc:
  # the instrumented one cannot be loaded there (libtsan "cannot allocate memory in static TLS").
  filter+=(-E '\.python_client$')
fi
ctest --test-dir "$build_dir" --output-on-failure -j"${CPFLOC_JOBS:-2}" --timeout 1200 "${filter[@]}" "$@"
