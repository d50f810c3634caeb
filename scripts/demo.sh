#!/usr/bin/env bash
# Installs what is missing, builds Release, fuses the built-in synthetic room into a TSDF,
# prints the integration report and writes the mesh as PLY (demo-out/room_mesh.ply).
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release > build.configure.log 2>&1 || { cat build.configure.log; exit 1; }
cmake --build build -j "${JOBS:-2}" --target clearance-bench
mkdir -p demo-out
echo "== Fusing the built-in room (60 rendered 640x480 depth frames) at 5 cm =="
build/bin/clearance-bench tsdf --dataset synthetic:room --voxel-size 0.05 --integrator projective \
  --repeat 1 --render-threads 2 --mesh-out demo-out/room_mesh.ply
echo
echo "mesh written to demo-out/room_mesh.ply (binary PLY; open it in MeshLab or Blender)"
