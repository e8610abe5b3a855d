#!/usr/bin/env bash
# Pose-prior benchmarks (issue 15, docs/BENCHMARKS.md "Pose priors and sequences"). Run by hand:
#   nice -n 10 bash scripts/prior_benchmarks.sh [dubrovnik] [trajectory] [real]
# dubrovnik:  the Dubrovnik-scale synthetic map (CPFLOC_DUBROVNIK_SCENE: a `cpfloc synth --points
#             1890000 --images 6044 --track-length 5 --queries 100 --features-per-query 5000
#             --descriptor-source CASTLE_DB` folder; ~4 GB, generated into out/ when unset and
#             deleted after), known focal, GPS-like priors (reference centre + 5 m noise per
#             horizontal axis, radius 50 m): global vs prior, interleaved A B A B ... in one run
#             (CPFLOC_DUBROVNIK_ROUNDS rounds, default 5), with the floor of a prior applied to
#             images: the global runs' stages a prior cannot shorten.
# trajectory: the hard-curve synthetic scene (100k points, 300 images, castle descriptors,
#             fountain clutter) with a vehicle trajectory of 100 frames at 0.995 query outliers
#             (global search localizes 49 % of scattered queries there): global vs the stream's
#             sequential priors vs per-frame GPS priors, through cpfloc-server + cpfloc-client
#             (CPFLOC_TRAJECTORY_OUTLIERS: the outlier share). Both sections use the defaults
#             (prior_hamming_slack 8 after a failure at tau) unless CPFLOC_PRIOR_HAMMING_SLACK
#             (bits), CPFLOC_PRIOR_SLACK_ON_FAILURE_ONLY or CPFLOC_PRIOR_REGION_MATCHING (0/1)
#             override them: the server's localizer.prior_* keys, `--param prior_*` for the
#             dubrovnik prior rounds and the real sets.
# real:       castle-P30 and south_building with a prior at each reference centre (20 m): the
#             largest centre difference against no prior.
# Output: out/prior_bench/*.txt and a summary on stdout. CPFLOC_BUILD_DIR: default build.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${CPFLOC_BUILD_DIR:-$root/build}
cpfloc=$build/src/tools/cpfloc
server_bin=$build/server/cpfloc-server
client_bin=$build/client/cpfloc-client
datasets=${CPFLOC_DATASETS:-$root/../shared/datasets}
castle_db=$datasets/strecha_castle_p30/map/database.db
fountain_db=$datasets/strecha_fountain_p11/map/database.db
out=$root/out/prior_bench
mkdir -p "$out"
what=("$@")
[ ${#what[@]} -eq 0 ] && what=(dubrovnik trajectory real)
log() { echo "[$(date -u +%H:%M:%S)] $*" >&2; }
py=/usr/bin/python3
export PYTHONPATH=$root/scripts${PYTHONPATH:+:$PYTHONPATH}  # pose_files.py

# GPS-like priors from reference poses: centre + N(0, sigma) per horizontal axis, sigma/2 up.
make_priors() {  # reference_poses out radius sigma seed
  "$py" - "$@" <<'PY'
import random, sys
from pose_files import read_poses
ref, out, radius, sigma, seed = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
rng = random.Random(seed)
with open(out, "w") as o:
    for name, (_, c) in read_poses(ref).items():
        c = c + [rng.gauss(0, sigma), rng.gauss(0, sigma), rng.gauss(0, sigma / 2)]
        o.write("%s %.6f %.6f %.6f %.3f\n" % (name, c[0], c[1], c[2], radius))
PY
}

# Median / localized / accuracy of diagnostics files (JSON lines) against reference poses.
summarize() {  # reference label=diag[:results] ...
  "$py" - "$@" <<'PY'
import json, sys
import numpy as np
from pose_files import read_poses
ref = {name: c for name, (_, c) in read_poses(sys.argv[1]).items()}
for arg in sys.argv[2:]:
    label, path = arg.split("=", 1)
    times, errors, localized, total, used, kept, fell, retried = [], [], 0, 0, 0, [], 0, 0
    for line in open(path):
        j = json.loads(line)
        total += 1
        t = j.get("timings_ms", {}).get("total")
        if t is not None:
            times.append(t)
        pr = j.get("prior")
        d = j.get("diagnostics", {})
        if pr is None and d.get("prior_given"):  # cpfloc-client's diagnostics
            pr = {"used": d.get("prior_used", False), "fell_back": d.get("prior_fell_back", False),
                  "slack_retry": d.get("prior_slack_retry", False),
                  "images_kept": int(d.get("prior_images_kept", 0))}
        if pr:
            used += pr.get("used", False)
            fell += pr.get("fell_back", False)
            retried += pr.get("slack_retry", False)
            kept.append(pr.get("images_kept", 0))
        if j.get("success") and j["name"] in ref:
            c = np.array(j["camera_center"])
            e = np.linalg.norm(c - ref[j["name"]])
            errors.append(e)
            localized += e <= 0.25
    errors = np.array(errors) if errors else np.array([np.inf])
    print("%-28s localized %3d/%d within 0.25 m (%d answered), median err %.2f cm, median time %.1f ms, "
          "p90 %.1f ms%s" % (label, localized, total, len(errors), 100 * np.median(errors), np.median(times),
                             np.percentile(times, 90),
                             "" if not kept else ", prior used %d, slack retried %d, fell back %d, images kept median %d"
                             % (used, retried, fell, np.median(kept))))
PY
}

if printf '%s\n' "${what[@]}" | grep -qx dubrovnik; then
  scene=${CPFLOC_DUBROVNIK_SCENE:-}
  generated=""
  if [ -z "$scene" ]; then
    scene=$out/synth_dubrovnik
    generated=1
    log "dubrovnik: generating the scene (~4 GB)"
    "$cpfloc" -q synth --out "$scene" --points 1890000 --images 6044 --track-length 5 --queries 100 \
      --features-per-query 5000 --descriptor-source "$castle_db" --threads 2 > /dev/null
  fi
  model=$out/dubrovnik.cpfm
  if [ ! -f "$model" ]; then
    log "dubrovnik: building the model"
    /usr/bin/time -v "$cpfloc" -q build --sparse "$scene/map" --database "$scene/map/database.db" \
      --out "$model" --threads 2 > "$out/dubrovnik_build.txt" 2>&1
  fi
  make_priors "$scene/queries/reference_poses.txt" "$out/dubrovnik_priors.txt" 50 5 1
  rounds=${CPFLOC_DUBROVNIK_ROUNDS:-5}
  for round in $(seq 1 "$rounds"); do
    for mode in global prior; do
      log "dubrovnik: round $round $mode"
      extra=()
      if [ "$mode" = prior ]; then
        extra=(--priors "$out/dubrovnik_priors.txt")
        [ -n "${CPFLOC_PRIOR_HAMMING_SLACK:-}" ] && extra+=(--param "prior_hamming_slack=$CPFLOC_PRIOR_HAMMING_SLACK")
        [ -n "${CPFLOC_PRIOR_SLACK_ON_FAILURE_ONLY:-}" ] && extra+=(--param "prior_slack_on_failure_only=$CPFLOC_PRIOR_SLACK_ON_FAILURE_ONLY")
        [ -n "${CPFLOC_PRIOR_REGION_MATCHING:-}" ] && extra+=(--param "prior_region_matching=$CPFLOC_PRIOR_REGION_MATCHING")
      fi
      "$cpfloc" -q localize --model "$model" --queries "$scene/queries/queries_with_intrinsics.txt" \
        --features "$scene/queries/query_features.db" --focal known --out "$out/dubrovnik_${mode}_$round.txt" \
        --diagnostics "$out/dubrovnik_${mode}_$round.jsonl" "${extra[@]}" > /dev/null
    done
  done
  echo "== dubrovnik (load $(cut -d' ' -f1-3 /proc/loadavg))"
  runs=()
  for round in $(seq 1 "$rounds"); do
    runs+=(global_$round="$out/dubrovnik_global_$round.jsonl" prior_$round="$out/dubrovnik_prior_$round.jsonl")
  done
  summarize "$scene/queries/reference_poses.txt" "${runs[@]}"
  # The floor of a prior applied to images (voting on): the stages it cannot shorten, per query
  # of the global runs, against their total (same run).
  # Also the prior / global ratio of each round's medians (A B interleaved) and their median.
  "$py" - "$out" "$rounds" <<'PY'
import json, sys
import numpy as np
out, rounds = sys.argv[1], int(sys.argv[2])
image_stages = ("voting", "visibility", "two_step", "qsr", "auxiliary_pose")
def timings(path):
    return [t for t in (json.loads(line).get("timings_ms", {}) for line in open(path)) if "total" in t]
ratios, floors = [], []
for r in range(1, rounds + 1):
    g, p = timings("%s/dubrovnik_global_%d.jsonl" % (out, r)), timings("%s/dubrovnik_prior_%d.jsonl" % (out, r))
    total = np.median([t["total"] for t in g])
    rest = np.median([t["total"] - sum(t.get(k, 0.0) for k in image_stages) for t in g])
    ratios.append(np.median([t["total"] for t in p]) / total)
    floors.append(rest / total)
    print("round %d: prior / global %.2fx; floor (stages a prior cannot shorten) %.1f of %.1f ms = %.2fx"
          % (r, ratios[-1], rest, total, floors[-1]))
print("median over %d rounds: prior / global %.2fx, floor %.2fx (target <= 0.5x)" % (rounds, np.median(ratios), np.median(floors)))
PY
  [ -n "$generated" ] && rm -rf "$scene"
fi

if printf '%s\n' "${what[@]}" | grep -qx trajectory; then
  dir=$out/trajectory
  rm -rf "$dir" "$dir.cpfm"
  log "trajectory: scene"
  "$cpfloc" -q synth --out "$dir" --points 100000 --images 300 --queries 100 --descriptor-source "$castle_db" \
    --outlier-descriptor-source "$fountain_db" --threads 2 --features-per-query 4000 \
    --query-outlier-fraction "${CPFLOC_TRAJECTORY_OUTLIERS:-0.995}" --trajectory "${CPFLOC_TRAJECTORY:-vehicle}" > /dev/null
  "$cpfloc" -q build --sparse "$dir/map" --database "$dir/map/database.db" --out "$dir.cpfm" --threads 2 > /dev/null
  q=$dir/queries
  "$cpfloc" -q localize --model "$dir.cpfm" --queries "$q/queries_with_intrinsics.txt" --features "$q/query_features.db" \
    --focal known --out "$out/traj_offline.txt" --diagnostics "$out/traj_offline.jsonl" > /dev/null
  rm -f "$out/ports.txt"
  # The server's prior options (docs/LOCALIZER.md "Pose priors"): its defaults unless overridden.
  {
    echo "localizer:"
    [ -n "${CPFLOC_PRIOR_HAMMING_SLACK:-}" ] && echo "  prior_hamming_slack: $CPFLOC_PRIOR_HAMMING_SLACK"
    [ -n "${CPFLOC_PRIOR_SLACK_ON_FAILURE_ONLY:-}" ] && echo "  prior_slack_on_failure_only: $( [ "$CPFLOC_PRIOR_SLACK_ON_FAILURE_ONLY" = 1 ] && echo true || echo false)"
    [ -n "${CPFLOC_PRIOR_REGION_MATCHING:-}" ] && echo "  prior_region_matching: $( [ "$CPFLOC_PRIOR_REGION_MATCHING" = 1 ] && echo true || echo false)"
    echo "  prior_fallback: true"
  } > "$out/traj_server.yaml"
  "$server_bin" --config "$out/traj_server.yaml" --listen 127.0.0.1:0 --model "traj=$dir.cpfm" \
    --port-file "$out/ports.txt" > "$out/server.log" 2>&1 &
  server_pid=$!
  for _ in $(seq 1 600); do [ -s "$out/ports.txt" ] && break; sleep 0.1; done
  address=$(head -1 "$out/ports.txt")
  run_client() {  # label extra...
    local label=$1; shift
    "$client_bin" --quiet replay --server "$address" --model traj --queries "$q/queries_with_intrinsics.txt" \
      --features "$q/query_features.db" --focal-mode known --out "$out/traj_$label.txt" \
      --diagnostics "$out/traj_$label.jsonl" "$@" > /dev/null || true
  }
  run_client global
  run_client stream --stream --timestamps "$q/timestamps.txt"
  run_client gps --priors "$q/priors.txt"
  run_client stream_gps --stream --timestamps "$q/timestamps.txt" --priors "$q/priors.txt"
  kill "$server_pid"; wait "$server_pid" || true
  echo "== trajectory ${CPFLOC_TRAJECTORY:-vehicle}, query outliers ${CPFLOC_TRAJECTORY_OUTLIERS:-0.995}, prior_hamming_slack ${CPFLOC_PRIOR_HAMMING_SLACK:-default 8}, slack on failure only ${CPFLOC_PRIOR_SLACK_ON_FAILURE_ONLY:-default 1} (load $(cut -d' ' -f1-3 /proc/loadavg))"
  summarize "$q/reference_poses.txt" offline_global="$out/traj_offline.jsonl" server_global="$out/traj_global.jsonl" \
    stream="$out/traj_stream.jsonl" gps_priors="$out/traj_gps.jsonl" stream_and_gps="$out/traj_stream_gps.jsonl"
  rm -rf "$dir" "$dir.cpfm"
fi

if printf '%s\n' "${what[@]}" | grep -qx real; then
  for dataset in strecha_castle_p30 south_building; do
    d=$datasets/$dataset
    m=$out/$dataset.cpfm
    [ -f "$m" ] || "$cpfloc" -q build --sparse "$d/map" --database "$d/map/database.db" --out "$m" --threads 2 > /dev/null
    make_priors "$d/queries/reference_poses.txt" "$out/${dataset}_priors.txt" 20 0 1
    for mode in global prior; do
      extra=()
      [ "$mode" = prior ] && extra=(--priors "$out/${dataset}_priors.txt")
      [ "$mode" = prior ] && [ -n "${CPFLOC_PRIOR_REGION_MATCHING:-}" ] && extra+=(--param "prior_region_matching=$CPFLOC_PRIOR_REGION_MATCHING")
      "$cpfloc" -q localize --model "$m" --queries "$d/queries/queries_with_intrinsics.txt" \
        --features "$d/queries/query_features.db" --out "$out/${dataset}_$mode.txt" \
        --diagnostics "$out/${dataset}_$mode.jsonl" "${extra[@]}" > /dev/null
    done
    echo "== $dataset"
    summarize "$d/queries/reference_poses.txt" global="$out/${dataset}_global.jsonl" prior="$out/${dataset}_prior.jsonl"
    "$py" - "$out/${dataset}_global.jsonl" "$out/${dataset}_prior.jsonl" <<'PY'
import json, sys
import numpy as np
a = {j["name"]: j for j in map(json.loads, open(sys.argv[1]))}
b = {j["name"]: j for j in map(json.loads, open(sys.argv[2]))}
d = [np.linalg.norm(np.array(a[n]["camera_center"]) - np.array(b[n]["camera_center"])) for n in a
     if a[n].get("success") and b[n].get("success")]
print("  both localized %d/%d; largest centre difference prior vs none %.4f cm" % (len(d), len(a), 100 * max(d)))
PY
  done
fi
