#!/usr/bin/env bash
# Shows the demo's result in a browser: starts clearanced on the map scripts/demo.sh saved
# (demo-out/maps/room.db; the room is replayed when it is missing), plans the demo arm around the
# table, and runs `clearance view` until Ctrl-C (http://127.0.0.1:8090/; VIEW_LISTEN=HOST:PORT
# changes it). With --screenshot FILE.png it instead takes a headless-Chromium screenshot of the
# page and exits: docs/viewer.png is made so (scripts/view-demo.sh --screenshot docs/viewer.png).
set -euo pipefail
cd "$(dirname "$0")/.."
shot=""
if [ "${1:-}" = "--screenshot" ]; then
  shot=${2:?--screenshot needs FILE.png}
  case "$shot" in /*) ;; *) shot="$PWD/$shot" ;; esac
fi

if [ -n "$shot" ]; then bash scripts/install-deps.sh --browser; else bash scripts/install-deps.sh; fi
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release > build.configure.log 2>&1 || { cat build.configure.log; exit 1; }
cmake --build build -j "${JOBS:-2}" --target clearanced clearance
out=demo-out/view
mkdir -p "$out" demo-out/maps
rm -f "$out/port" "$out/view-port"
build/bin/clearanced --listen 127.0.0.1:0 --port-file "$out/port" --map-dir demo-out/maps --voxel-size 0.05 \
  2> "$out/clearanced.log" &
daemon=$!
view=""
trap 'kill $daemon $view 2>/dev/null || true' EXIT
for _ in $(seq 1 500); do [ -s "$out/port" ] && break; sleep 0.02; done
[ -s "$out/port" ] || { echo "clearanced did not start:"; cat "$out/clearanced.log"; exit 1; }
cli() { build/bin/clearance --server "127.0.0.1:$(cat "$out/port")" "$@"; }

if [ -f demo-out/maps/room.db ]; then
  cli load room.db
else
  cli replay --dataset synthetic:room > /dev/null
fi
# The demo's arm: from beside the table, below its top, to over it (the straight line is refused).
cli plan --urdf scripts/data/demo_arm.urdf --start 0.11,-1.2,-2.0,0.05 --goal 0.84,-0.98,-0.81,-0.95 \
  --planner RRTConnect+chomp --time 2 2> /dev/null | head -2

if [ -z "$shot" ]; then
  cli view --listen "${VIEW_LISTEN:-127.0.0.1:8090}" --z 0.8
  exit 0
fi
command -v chromium > /dev/null || { echo "view-demo: --screenshot needs chromium (apt install chromium)"; exit 1; }
cli view --listen 127.0.0.1:0 --z 0.8 --port-file "$out/view-port" > "$out/view.log" 2>&1 &
view=$!
for _ in $(seq 1 500); do [ -s "$out/view-port" ] && break; sleep 0.02; done
[ -s "$out/view-port" ] || { echo "clearance view did not start:"; cat "$out/view.log"; exit 1; }
chromium --headless --no-sandbox --disable-gpu --enable-unsafe-swiftshader --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync --user-data-dir="$out/profile" \
  --window-size=1280,800 --virtual-time-budget=4000 --screenshot="$shot" \
  "http://127.0.0.1:$(cat "$out/view-port")/?still=1" 2> "$out/chromium.log"
echo "view-demo: screenshot written to $shot"
