#!/usr/bin/env bash
# The 10 M / Dubrovnik-scale latency ratio (issue 16) measured in rounds: per round, one
# `cpfloc localize` run of each map's own 100 queries back to back (known focal, one thread),
# the ratio of their medians; the machine's slow phases then hit every map of a round alike.
# Prints each round and the median of the round ratios. Not run in CI.
# Usage: CPFLOC_DUBROVNIK_MODEL=M CPFLOC_DUBROVNIK_SCENE=DIR CPFLOC_10M_MODEL=M[:M2...] \
#          CPFLOC_10M_SCENE=DIR bash scripts/scale_pairs.sh [ROUNDS=8]
# (the scenes are `cpfloc synth` outputs with queries/; the models built from them, as in
# scripts/run_benchmarks.sh full and scale). Several 10 M models (colon-separated: builds of the
# same scene with other options, e.g. `--words`) all run in every round, each against that
# round's Dubrovnik-scale run.
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-8}
cpfloc=${CPFLOC_BUILD_DIR:-build}/src/tools/cpfloc
out=${CPFLOC_BENCH_DIR:-out/benchmarks}/scale_pairs
mkdir -p "$out"
: "${CPFLOC_DUBROVNIK_MODEL:?set it to the Dubrovnik-scale model}" "${CPFLOC_DUBROVNIK_SCENE:?}"
: "${CPFLOC_10M_MODEL:?set it to the 10 M-point model(s)}" "${CPFLOC_10M_SCENE:?}"
IFS=: read -ra big_models <<< "$CPFLOC_10M_MODEL"
for m in "$CPFLOC_DUBROVNIK_MODEL" "${big_models[@]}"; do
  [ -f "$m" ] || { echo "scale_pairs: model '$m' does not exist" >&2; exit 2; }
done
run() {  # model scene diagnostics
  "$cpfloc" -q localize --model "$1" --queries "$2/queries/queries_with_intrinsics.txt" \
    --features "$2/queries/query_features.db" --focal known --diagnostics "$3" --out "$3.poses" > /dev/null
}
for r in $(seq 1 "$rounds"); do
  run "$CPFLOC_DUBROVNIK_MODEL" "$CPFLOC_DUBROVNIK_SCENE" "$out/dubrovnik_$r.jsonl"
  for i in "${!big_models[@]}"; do
    run "${big_models[$i]}" "$CPFLOC_10M_SCENE" "$out/10m_${i}_$r.jsonl"
  done
done
python3 - "$out" "$rounds" "${big_models[@]}" <<'P'
import json, statistics, sys
out, rounds, models = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
def median_total(path):
    return statistics.median(json.loads(line)["timings_ms"]["total"] for line in open(path))
ratios = [[] for _ in models]
for r in range(1, rounds + 1):
    d = median_total(f"{out}/dubrovnik_{r}.jsonl")
    cells = []
    for i in range(len(models)):
        b = median_total(f"{out}/10m_{i}_{r}.jsonl")
        ratios[i].append(b / d)
        cells.append(f"10 M[{i}] {b:.2f} ms, ratio {b / d:.3f}")
    print(f"round {r}: Dubrovnik {d:.2f} ms; " + "; ".join(cells))
for i, model in enumerate(models):
    rs = ratios[i]
    print(f"10 M[{i}] {model}: median of the {rounds} round ratios {statistics.median(rs):.3f} "
          f"(min {min(rs):.3f}, max {max(rs):.3f})")
P
