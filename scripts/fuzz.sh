#!/usr/bin/env bash
# Runs every libFuzzer target, niced, one at a time (CPFLOC_FUZZ_PARALLEL=N: N at a time):
#   scripts/fuzz.sh [SECONDS] [TARGET...]      (default 60 s each; all targets)
# Builds build-fuzz (clang, -DCPFLOC_FUZZ=ON: ASan + UBSan + coverage), writes the seed corpora
# from the castle data set (tests/fuzz/fuzz_seeds.cc, nothing large in git), and keeps a corpus
# per target in out/fuzz/corpus/<target> that grows from run to run. Crashing inputs land in
# out/fuzz/crashes/<target>/: minimise them, copy them to tests/fuzz/regressions/<target>/ (the
# normal build replays them in ctest), fix the bug. Per target the summary gives executions,
# executions per second, coverage (cov: edges, ft: features) and corpus size, in
# out/fuzz/summary.txt (and docs/RELIABILITY.md).
# Environment: CPFLOC_DATASETS (default ../shared/datasets), CPFLOC_FUZZ_JOBS (build jobs, 2),
# CPFLOC_FUZZ_PARALLEL (targets run at once, 1), CPFLOC_FUZZ_SKIP_BUILD=1 (use the built fuzzers),
# CPFLOC_FUZZ_SUMMARY (summary file; give each of several concurrent runs its own).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
all_targets=(localize_request model_file colmap_text colmap_binary feature_database query_list pose_file server_config)
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${all_targets[@]}")
datasets=${CPFLOC_DATASETS:-$(cd .. && pwd)/shared/datasets}
castle="$datasets/strecha_castle_p30"
[ -d "$castle" ] || { echo "fuzz.sh: $castle is missing (set CPFLOC_DATASETS)" >&2; exit 1; }
clang=$(command -v clang++-14 || command -v clang++ || true)
[ -n "$clang" ] || { echo "fuzz.sh: clang++ is missing: apt-get install clang-14 libclang-rt-14-dev" >&2; exit 1; }

# Fuzzers: clang at -O1 (fast to build, the usual level for fuzzing) with ASan + UBSan.
build=${CPFLOC_FUZZ_BUILD_DIR:-build-fuzz}
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fuzzers=()
for t in "${targets[@]}"; do fuzzers+=("${t}_fuzz"); done
if [ "${CPFLOC_FUZZ_SKIP_BUILD:-0}" = 1 ]; then
  # The fuzzers are built already (e.g. while a build of other targets runs in $build).
  for f in "${fuzzers[@]}"; do
    [ -x "$build/tests/fuzz/$f" ] || { echo "fuzz.sh: $build/tests/fuzz/$f is not built" >&2; exit 1; }
  done
else
  cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
    -DCMAKE_CXX_COMPILER="$clang" -DCPFLOC_FUZZ=ON "${launcher[@]}" >/dev/null
  nice -n 10 cmake --build "$build" -j"${CPFLOC_FUZZ_JOBS:-2}" --target "${fuzzers[@]}"
fi

# Seeds: written by the normal build's fuzz_seeds (no instrumentation needed).
out=out/fuzz
seeds=$out/seeds
if [ ! -f "$seeds/castle.cpfm" ]; then
  normal=${CPFLOC_BUILD_DIR:-build}
  [ -f "$normal/CMakeCache.txt" ] || cmake -S . -B "$normal" -DCMAKE_BUILD_TYPE=Release >/dev/null
  nice -n 10 cmake --build "$normal" -j"${CPFLOC_FUZZ_JOBS:-2}" --target fuzz_seeds
  rm -rf "$seeds"
  CPFLOC_SOURCE_DIR=$PWD nice -n 10 "$normal/tests/fuzz/fuzz_seeds" "$castle" "$seeds"
fi
export CPFLOC_FUZZ_MODEL=$PWD/$seeds/castle.cpfm
# A 16 MB quarantine (default 256 MB) and 5-frame allocation stacks: freed memory is reused while
# its pages are still mapped, so each input page-faults less fresh memory in (feature_database
# 1.8x, model_file ~1.25x the executions per CPU-second; docs/RELIABILITY.md). A use after free
# within one input is still caught; replay a crash (the regression replay, or the fuzzer on the
# one file) for full allocation stacks.
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:quarantine_size_mb=16:malloc_context_size=5${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
summary=${CPFLOC_FUZZ_SUMMARY:-$out/summary.txt}
# One target: run it, then write its summary line to $out/<target>.summary.
run_target() {
  local t=$1 corpus=$out/corpus/$1 crashes=$out/crashes/$1 log=$out/$1.log
  mkdir -p "$corpus" "$crashes"
  local extra=()
  [ -d "tests/fuzz/regressions/$t" ] && extra+=("tests/fuzz/regressions/$t")
  echo "fuzz.sh: $t for ${seconds} s (log $log)"
  local rc=0
  nice -n 10 "$build/tests/fuzz/${t}_fuzz" -max_total_time="$seconds" -print_final_stats=1 -rss_limit_mb=6144 \
    -timeout=30 -artifact_prefix="$crashes/" "$corpus" "$seeds/$t" "${extra[@]}" > "$log" 2>&1 || rc=$?
  local runs speed last cov ft corp found
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1 || true)
  speed=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1 || true)
  last=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
  cov=$(echo "$last" | grep -o 'cov: [0-9]*' | grep -o '[0-9]*' || true)
  ft=$(echo "$last" | grep -o 'ft: [0-9]*' | grep -o '[0-9]*' || true)
  corp=$(echo "$last" | grep -o 'corp: [0-9]*' | grep -o '[0-9]*' || true)
  # slow-unit-* are inputs slower than libFuzzer's -report_slow_units (10 s), kept to look at:
  # not failures. Everything else (crash-, leak-, timeout-, oom-) is one.
  found=$(find "$crashes" -type f ! -name 'slow-unit-*' | wc -l)
  slow=$(find "$crashes" -type f -name 'slow-unit-*' | wc -l)
  printf '%-18s rc=%-3s runs=%-10s exec/s=%-7s cov=%-6s ft=%-7s corpus=%-6s crashes=%s slow=%s\n' \
    "$t" "$rc" "${runs:-?}" "${speed:-?}" "${cov:-?}" "${ft:-?}" "${corp:-?}" "$found" "$slow" > "$out/$t.summary"
  cat "$out/$t.summary"
}
# CPFLOC_FUZZ_PARALLEL targets at a time (default 1: the other core stays free for others).
parallel=${CPFLOC_FUZZ_PARALLEL:-1}
[[ "$parallel" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz.sh: CPFLOC_FUZZ_PARALLEL=$parallel is not a positive integer" >&2; exit 1; }
for t in "${targets[@]}"; do
  rm -f "$out/$t.summary"
  while [ "$(jobs -rp | wc -l)" -ge "$parallel" ]; do wait -n || true; done
  run_target "$t" &
done
wait
status=0
: > "$summary.new"
for t in "${targets[@]}"; do
  if [ -f "$out/$t.summary" ]; then
    cat "$out/$t.summary" >> "$summary.new"
    grep -q 'rc=0 ' "$out/$t.summary" || status=1
  else
    echo "$t: no summary (the run did not finish)" >> "$summary.new"; status=1
  fi
done
mv "$summary.new" "$summary"
echo "fuzz.sh: summary in $summary"
exit $status
