#!/usr/bin/env bash
# "Deviations from the paper, measured" (docs/BENCHMARKS.md): `cpfloc deviations` on every shared
# real set, both focal modes, one process per set (each variant on the same queries).
#   bash scripts/paper_deviations.sh [out_dir]      -> out_dir/NAME.deviations.txt (default out/deviations)
# Then the paper preset, and the preset with our refinement, over CPFLOC_PAPER_SEEDS RANSAC seeds
# (default 20; 0 skips): per set, focal mode and query, in how many seeds the pose is within
# (0.25 m, 2 deg), and in how many every query is (-> out_dir/paper_seeds.txt): whether a miss
# is the seed's or the method's.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
data=${CPFLOC_DATASETS:-$root/../shared/datasets}
out=${1:-$root/out/deviations}
cpfloc=$root/build/src/tools/cpfloc
mkdir -p "$out"

model() {  # name map_dir
  [ -f "$out/$1.cpfm" ] || "$cpfloc" -q build --sparse "$2" --database "$2/database.db" --out "$out/$1.cpfm"
}
run() {  # name model queries_dir
  local queries=$3
  "$cpfloc" -q deviations --model "$out/$2.cpfm" --queries "$queries/queries_with_intrinsics.txt" \
    --features "$queries/query_features.db" --reference "$queries/reference_poses.txt" \
    --focal both --out-dir "$out/$1" | tee "$out/$1.deviations.txt"
}

model castle "$data/strecha_castle_p30/map"
model fountain "$data/strecha_fountain_p11/map"
model south_building "$data/south_building/map"
run castle castle "$data/strecha_castle_p30/queries"
run castle_p19 castle "$data/strecha_castle_p19_on_p30/queries"
run fountain fountain "$data/strecha_fountain_p11/queries"
run south_building south_building "$data/south_building/queries"

seeds=${CPFLOC_PAPER_SEEDS:-20}
if [ "$seeds" -gt 0 ]; then
  for pair in castle:castle:strecha_castle_p30 castle_p19:castle:strecha_castle_p19_on_p30 \
              fountain:fountain:strecha_fountain_p11 south_building:south_building:south_building; do
    IFS=: read -r name model_name dataset <<< "$pair"
    queries=$data/$dataset/queries
    for focal in known unknown; do
      for variant in paper paper_refined; do
        extra=()
        [ "$variant" = paper_refined ] && extra=(--param refine_final_pose=1)
        mkdir -p "$out/seeds/$variant/$name.$focal"
        for seed in $(seq 1 "$seeds"); do
          "$cpfloc" -q localize --model "$out/$model_name.cpfm" --queries "$queries/queries_with_intrinsics.txt" \
            --features "$queries/query_features.db" --focal "$focal" --preset paper --param "ransac_seed=$seed" \
            "${extra[@]}" --out "$out/seeds/$variant/$name.$focal/$seed.txt" > /dev/null
        done
      done
    done
  done
  PYTHONPATH=$root/scripts /usr/bin/python3 - "$out" "$data" "$seeds" <<'PY' | tee "$out/paper_seeds.txt"
import glob, math, sys
import numpy as np
from pose_files import read_poses
out, data, seeds = sys.argv[1], sys.argv[2], int(sys.argv[3])
datasets = {"castle": "strecha_castle_p30", "castle_p19": "strecha_castle_p19_on_p30",
            "fountain": "strecha_fountain_p11", "south_building": "south_building"}
for variant, title in (("paper", "paper preset"), ("paper_refined", "paper preset + our refinement")):
  print("%s over %d RANSAC seeds: per query, seeds within (0.25 m, 2 deg) and the median position error" % (title, seeds))
  for name, dataset in datasets.items():
    ref = read_poses("%s/%s/queries/reference_poses.txt" % (data, dataset))
    for focal in ("known", "unknown"):
        runs = [read_poses(f) for f in sorted(glob.glob("%s/seeds/%s/%s.%s/*.txt" % (out, variant, name, focal)))]
        if not runs:
            continue
        all_within = 0
        per_query = {q: [] for q in ref}
        for run in runs:
            ok = True
            for q, (R0, c0) in ref.items():
                if q not in run:
                    per_query[q].append((math.inf, False))
                    ok = False
                    continue
                R, c = run[q]
                angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(R @ R0.T) - 1) / 2))))
                e = float(np.linalg.norm(c - c0))
                within = e <= 0.25 and angle <= 2.0
                per_query[q].append((e, within))
                ok = ok and within
            all_within += ok
        misses = [(q, v) for q, v in per_query.items() if sum(w for _, w in v) < len(runs)]
        print("%-15s %-7s every query within in %2d of %d seeds; queries ever outside: %s" % (
            name, focal, all_within, len(runs),
            ", ".join("%s %d/%d (median %.2f m)" % (q, sum(w for _, w in v), len(v), np.median([e for e, _ in v]))
                      for q, v in sorted(misses)) or "none"))
PY
fi
