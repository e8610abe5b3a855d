#!/usr/bin/env bash
# The main job, end to end: installs what is missing, builds, makes a compact model (from a
# synthetic COLMAP reconstruction, or from the COLMAP dataset folder given), starts
# cpfloc-server on loopback, replays the queries through cpfloc-client, prints the accuracy
# table from `cpfloc eval` (the server's results beside an offline `cpfloc localize` run) and
# stops the server cleanly.
# Usage: bash scripts/demo.sh [COLMAP_DATASET_DIR]   (e.g. ../shared/datasets/strecha_castle_p30)
# A dataset folder holds map/ (COLMAP model + database.db) and queries/ (queries_with_intrinsics.txt
# or query_list.txt, query_features.db or images/, and reference_poses.txt for the accuracy).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh
build_dir=${CPFLOC_BUILD_DIR:-build}
cpfloc="$build_dir/src/tools/cpfloc"
server_bin="$build_dir/server/cpfloc-server"
client="$build_dir/client/cpfloc-client"
work=${CPFLOC_DEMO_DIR:-out/demo}
mkdir -p "$work"

if [ $# -ge 1 ]; then
  dataset=${1%/}
else
  dataset="$work/synthetic"
  if [ ! -d "$dataset/map" ]; then
    rm -rf "$dataset"
    "$cpfloc" synth --out "$dataset"
  fi
fi
name=$(basename "$dataset")
model="$work/$name.cpfm"
"$cpfloc" build --sparse "$dataset/map" --database "$dataset/map/database.db" --out "$model"
"$cpfloc" inspect "$model"

queries="$dataset/queries/queries_with_intrinsics.txt"
[ -f "$queries" ] || queries="$dataset/queries/query_list.txt"
if [ -f "$dataset/queries/query_features.db" ]; then
  features=(--features "$dataset/queries/query_features.db")
  offline_features="$dataset/queries/query_features.db"
else
  features=(--images "$dataset/queries/images")
  offline_features="$dataset/queries/images"
fi

# The server on 127.0.0.1, port 0: it picks a free port and writes it to the port file.
port_file="$work/server.port"
rm -f "$port_file"
"$server_bin" --listen 127.0.0.1:0 --port-file "$port_file" --model "$name=$model" >"$work/server.log" 2>&1 &
server_pid=$!
stop_server() {
  if kill -0 "$server_pid" 2>/dev/null; then
    kill -TERM "$server_pid"
    wait "$server_pid" || true
  fi
}
trap stop_server EXIT
for _ in $(seq 1 200); do
  [ -s "$port_file" ] && break
  kill -0 "$server_pid" 2>/dev/null || { cat "$work/server.log" >&2; echo "demo: cpfloc-server exited" >&2; exit 1; }
  sleep 0.1
done
[ -s "$port_file" ] || { cat "$work/server.log" >&2; echo "demo: cpfloc-server wrote no port file" >&2; exit 1; }
address=$(head -n 1 "$port_file")
echo "demo: cpfloc-server (pid $server_pid) serves model '$name' on $address; log in $work/server.log"

"$client" models --server "$address"
"$client" replay --server "$address" --model "$name" --queries "$queries" "${features[@]}" \
  --out "$work/server_results.txt" --diagnostics "$work/server_diagnostics.jsonl" --concurrency 2

# The same queries offline, for comparison: a deployed server should score exactly alike.
"$cpfloc" localize --model "$model" --queries "$queries" --features "$offline_features" \
  --out "$work/offline_results.txt" --diagnostics "$work/offline_diagnostics.jsonl"

reference="$dataset/queries/reference_poses.txt"
if [ ! -f "$reference" ]; then
  echo "demo: no $reference; accuracy not evaluated"
elif "$cpfloc" eval --help >/dev/null 2>&1; then
  "$cpfloc" eval --reference "$reference" --queries "$queries" --model "$model" \
    --results "$work/server_results.txt" --label server --diagnostics "$work/server_diagnostics.jsonl" \
    --results "$work/offline_results.txt" --label offline --diagnostics "$work/offline_diagnostics.jsonl"
else
  echo "demo: this build has no 'cpfloc eval'; results are in $work/server_results.txt"
fi

# Clean stop: SIGTERM drains the requests in flight and exits 0.
trap - EXIT
kill -TERM "$server_pid"
server_status=0
wait "$server_pid" || server_status=$?
echo "demo: cpfloc-server stopped (exit $server_status)"
exit "$server_status"
