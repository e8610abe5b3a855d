#!/usr/bin/env bash
# The 10 M / Dubrovnik-scale latency ratio (issue 16) measured in pairs: per round, one
# `cpfloc localize` run of each map's own 100 queries back to back (known focal, one thread),
# the ratio of their medians; the machine's slow phases then hit both maps of a round alike.
# Prints each round and the median of the round ratios. Not run in CI.
# Usage: CPFLOC_DUBROVNIK_MODEL=M CPFLOC_DUBROVNIK_SCENE=DIR CPFLOC_10M_MODEL=M CPFLOC_10M_SCENE=DIR \
#          bash scripts/scale_pairs.sh [ROUNDS=8]
# (the scenes are `cpfloc synth` outputs with queries/; the models built from them, as in
# scripts/run_benchmarks.sh full and scale).
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-8}
cpfloc=${CPFLOC_BUILD_DIR:-build}/src/tools/cpfloc
out=${CPFLOC_BENCH_DIR:-out/benchmarks}/scale_pairs
mkdir -p "$out"
: "${CPFLOC_DUBROVNIK_MODEL:?set it to the Dubrovnik-scale model}" "${CPFLOC_DUBROVNIK_SCENE:?}"
: "${CPFLOC_10M_MODEL:?set it to the 10 M-point model}" "${CPFLOC_10M_SCENE:?}"
run() {  # model scene diagnostics
  "$cpfloc" -q localize --model "$1" --queries "$2/queries/queries_with_intrinsics.txt" \
    --features "$2/queries/query_features.db" --focal known --diagnostics "$3" --out "$3.poses" > /dev/null
}
for r in $(seq 1 "$rounds"); do
  run "$CPFLOC_DUBROVNIK_MODEL" "$CPFLOC_DUBROVNIK_SCENE" "$out/dubrovnik_$r.jsonl"
  run "$CPFLOC_10M_MODEL" "$CPFLOC_10M_SCENE" "$out/10m_$r.jsonl"
done
python3 - "$out" "$rounds" <<'P'
import json, statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
def median_total(path):
    return statistics.median(json.loads(line)["timings_ms"]["total"] for line in open(path))
ratios = []
for r in range(1, rounds + 1):
    d, b = median_total(f"{out}/dubrovnik_{r}.jsonl"), median_total(f"{out}/10m_{r}.jsonl")
    ratios.append(b / d)
    print(f"round {r}: Dubrovnik {d:.2f} ms, 10 M {b:.2f} ms, ratio {b / d:.3f}")
print(f"median of the {rounds} round ratios: {statistics.median(ratios):.3f} "
      f"(min {min(ratios):.3f}, max {max(ratios):.3f})")
P
