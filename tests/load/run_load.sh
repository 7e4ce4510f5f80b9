#!/usr/bin/env bash
# Bounded load run for issue 7's measurements, against 127.0.0.1 only:
#   tests/load/run_load.sh BUILD_DIR [SCENES] [REQUESTS_PER_LEVEL] [SECONDS_PER_LEVEL]
# Starts citypose-server (--workers 2) on the shipped demo city, makes SCENES synthetic scenes
# with citypose-synth if they are not there yet, runs citypose-loadgen at 1, 2 and 4 clients,
# then SIGTERMs the server and checks it exits 0. Every step has a time limit.
# MAP=FILE SCENE_DIR=DIR use existing scenes (NAME.jpg + NAME.json) made from FILE instead, e.g.
#   MAP=../shared/data/osm/nyc-lower-east-side.osm.pbf SCENE_DIR=/tmp/synth-les100
set -euo pipefail
build=${1:?build dir}
scenes=${2:-8}
requests=${3:-40}
seconds=${4:-60}
root=$(cd "$(dirname "$0")/../.." && pwd)
work=$(mktemp -d /tmp/citypose-load.XXXXXX)
trap 'kill "${server_pid:-}" 2>/dev/null || true; rm -rf "$work"' EXIT

map=${MAP:-$root/data/demo-city.osm}
# Synthetic scenes with ground truth when citypose-synth can make them, else drawn stand-ins.
if [[ -n "${SCENE_DIR:-}" ]]; then
  ln -s "$(cd "$SCENE_DIR" && pwd)" "$work/scenes"
elif ! timeout 300 "$build/tools/citypose-synth" --map "$root/data/demo-city.osm" --count "$scenes" \
    --seed 7 --out "$work/scenes" > "$work/synth.log" 2>&1; then
  echo "citypose-synth failed ($(tail -c 200 "$work/synth.log")); using stand-in photos"
  rm -rf "$work/scenes"
  "$build/tests/citypose-loadgen" --make-scenes "$work/scenes" --count "$scenes"
fi
"$build/server/citypose-server" --map "$map" --workers 2 --port 0 ${FACADE_MODEL:+--facade-model "$FACADE_MODEL"} \
  --listen 127.0.0.1 --port-file "$work/port" --no-access-log 2> "$work/server.log" &
server_pid=$!
for _ in $(seq 1 300); do [[ -s "$work/port" ]] && break; sleep 0.1; done
port=$(cat "$work/port")
echo "server pid $server_pid on port $port; RSS at rest: $(grep VmRSS /proc/$server_pid/status)"
timeout $((seconds * 3 + 60)) "$build/tests/citypose-loadgen" --port "$port" --scenes "$work/scenes" \
  --concurrency 1,2,4 --requests "$requests" --seconds "$seconds" --server-pid "$server_pid"
echo "RSS after the run: $(grep VmRSS /proc/$server_pid/status)"
kill -TERM "$server_pid"
timeout 30 tail --pid="$server_pid" -f /dev/null
wait "$server_pid" && echo "server exited 0 after SIGTERM"
