#!/usr/bin/env bash
# The whole service in one run: installs what is missing, builds Release, starts clearanced on a
# free loopback port, replays the built-in synthetic room through the `clearance` CLI (with
# progress), prints the map info, asks a distance and a sphere check, writes the mesh
# (demo-out/room_mesh.ply) and an ESDF slice (demo-out/room_slice.png), plans a drone path and an
# arm path through the room (demo-out/drone_path.csv, demo-out/arm_path.json: the arm's straight
# line is refused, the planned path goes around the table and is re-checked), compares ESDF and
# occupancy (OctoMap) checking on the same states, saves the map, prints the `clearance view`
# commands that show it, and stops the daemon with SIGTERM.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release > build.configure.log 2>&1 || { cat build.configure.log; exit 1; }
cmake --build build -j "${JOBS:-2}" --target clearanced clearance
mkdir -p demo-out
rm -f demo-out/port

build/bin/clearanced --listen 127.0.0.1:0 --port-file demo-out/port --map-dir demo-out/maps \
  --voxel-size 0.05 --set map.occupancy_enabled=true --set occupancy.discretize=true \
  2> demo-out/clearanced.log &
daemon=$!
trap 'kill $daemon 2>/dev/null || true' EXIT
for _ in $(seq 1 500); do [ -s demo-out/port ] && break; sleep 0.02; done
[ -s demo-out/port ] || { echo "clearanced did not start:"; cat demo-out/clearanced.log; exit 1; }
server="127.0.0.1:$(cat demo-out/port)"
cli() { build/bin/clearance --server "$server" "$@"; }
echo "== clearanced listening on $server (log: demo-out/clearanced.log) =="

echo "== Replaying the built-in room (60 rendered 640x480 depth frames) =="
cli replay --dataset synthetic:room
echo
echo "== Queries =="
cli query 1.0 2.0 1.0
cli query 1.0 2.0 1.0 --radius 0.3
echo
echo "== Outputs =="
cli mesh --out demo-out/room_mesh.ply
cli slice --z 1.0 --out demo-out/room_slice.png
echo
echo "== Planning =="
drone=(--free-sphere 0.15 --bounds -4.5,-3.5,0.3,4.5,3.5,2.5)
echo "-- a drone (a 15 cm sphere) past the pillar at (2.5, -2), RRTConnect + chomp on the ESDF:"
cli plan "${drone[@]}" --start 2.5,-1.0,1.2 --goal 2.5,-3.0,1.2 --planner RRTConnect+chomp --time 2 \
  --out demo-out/drone_path.csv
arm=(--urdf scripts/data/demo_arm.urdf)
arm_start=0.11,-1.2,-2.0,0.05   # the hand beside the table, below its top
arm_goal=0.84,-0.98,-0.81,-0.95 # the hand over the table top
echo "-- a 4-joint arm beside the table (scripts/data/demo_arm.urdf): its hand from beside the table,"
echo "   below the top, to over it. The straight joint-space line would drive it through the table top:"
set +e
cli check "${arm[@]}" --states "$arm_start;$arm_goal" --trajectory
straight=$?
set -e
if [ "$straight" -ne 3 ]; then echo "demo: the straight line was expected to be refused (exit 3), got $straight"; exit 1; fi
echo "-- so the planner goes around the table's edge (RRTConnect + chomp on the ESDF):"
cli plan "${arm[@]}" --start "$arm_start" --goal "$arm_goal" --planner RRTConnect+chomp --time 2 \
  --out demo-out/arm_path.json
echo "-- the planned arm path re-checked as a trajectory (every waypoint and the motions between):"
cli check "${arm[@]}" --states-file demo-out/arm_path.json --trajectory
echo "-- the drone path re-checked as a trajectory:"
cli check "${drone[@]}" --states-file demo-out/drone_path.csv --trajectory || true
echo "-- ESDF vs occupancy (FCL on the daemon's OctoMap of the same scans), 20000 random drone states:"
cli check "${drone[@]}" --random 20000 --unknown free --compare
cli save room.db
kill -TERM $daemon
wait $daemon
trap - EXIT
echo
echo "clearanced stopped cleanly. Open demo-out/room_mesh.ply in MeshLab or Blender,"
echo "demo-out/room_slice.png in an image viewer; the paths are demo-out/drone_path.csv (time, x, y, z)"
echo "and demo-out/arm_path.json (map saved to demo-out/maps/room.db)."
echo
echo "== See it =="
echo "The map, the arm's path around the table (animated), an ESDF slice and its scale, in a browser:"
echo "  scripts/view-demo.sh    # clearanced on demo-out/maps/room.db, the arm planned again, then"
echo "                          # clearance view --listen 127.0.0.1:8090: open http://127.0.0.1:8090/"
