#!/usr/bin/env bash
# Runs the planning benchmarks (docs/benchmarks.md "Planning benchmarks") over the MotionBenchMaker Panda
# problems and writes one JSON object per line to bench-results/plan.jsonl and checks.jsonl.
# Usage: scripts/bench-plan.sh [ROBOT_DIR] [OCCUPANCY_PER_FAMILY]
#   ROBOT_DIR             default ../shared/robots/franka_panda/vamp
#   OCCUPANCY_PER_FAMILY  problems per family for the occupancy checker on perceived maps
#                         (its OctoMap takes ~8 s per problem to build at 2 cm; default 3; 0 = all)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-../shared/robots/franka_panda/vamp}
occupancy_per_family=${2:-3}
bench=build/bin/clearance-bench
[ -x "$bench" ] || { echo "build first: scripts/test.sh or cmake --build build" >&2; exit 1; }
[ -f "$dir/problems.tar.bz2" ] || { echo "no MotionBenchMaker problems at $dir" >&2; exit 1; }
mkdir -p bench-results
: > bench-results/plan.jsonl
: > bench-results/checks.jsonl
common=(--problems "$dir/problems.tar.bz2" --robot "$dir/panda_spherized.urdf" --srdf "$dir/panda.srdf" --time-limit 1)
run() { echo "+ clearance-bench $*" >&2; "$bench" "$@" --json >> "bench-results/$1.jsonl"; }
run checks --robot "$dir/panda_spherized.urdf" --srdf "$dir/panda.srdf" --repeat 5
run plan "${common[@]}" --map perceived --checker esdf --planner RRTConnect+chomp
# Grasps the map puts within the margin left by an escape, edges of 0.3 rad, the TSDF truncated
# at 2 voxels (exact renders need no more; 3 thickens the cage's bars), ESDF sites at box edges and
# corners (they halve the map's overstatement there, so the margin can be 1.25 cm, not 1.5), and
# unobserved space as ESDF surface (faces seen only at grazing angles, undersides no camera sees).
run plan "${common[@]}" --map perceived --checker esdf --planner RRTConnect+chomp --margin 0.0125 --range 0.3 --truncation-voxels 2 --sites edge,frontier
# With depth edges whose far sides take the nearest return's distance, and TSDF distances past
# convex edges and corners, the map overstates less there (see docs/decisions.md), so the margin can be 1 cm.
run plan "${common[@]}" --map perceived --checker esdf --planner RRTConnect+chomp --margin 0.01 --range 0.3 --truncation-voxels 2 --sites edge,frontier --depth-edge 0.02 --depth-edge-nearest --tsdf-bound
# The same map, the search asking 1.25 cm for half the budget and then 1 cm on the same trees
# (PlanRequest::preferred_margin_m): the larger margin wherever the scene leaves room for it.
run plan "${common[@]}" --map perceived --checker esdf --planner RRTConnect+chomp --margin 0.01 --preferred-margin 0.0125 --range 0.3 --truncation-voxels 2 --sites edge,frontier --depth-edge 0.02 --depth-edge-nearest --tsdf-bound
# And the depth images' returns as ESDF sites too (EsdfConfig::return_sites; all three sites are
# the default): past turned corners and rims the map comes down to within millimetres of the truth.
run plan "${common[@]}" --map perceived --checker esdf --planner RRTConnect+chomp --margin 0.01 --preferred-margin 0.0125 --range 0.3 --truncation-voxels 2 --depth-edge 0.02 --depth-edge-nearest --tsdf-bound
# The same maps' distance errors near the primitives, by region (no planning), on 10 problems per family.
errors=("${common[@]}" --map perceived --truncation-voxels 2 --sites edge,frontier --margin 0.0125 --map-errors --per-family 10)
run plan "${errors[@]}"
run plan "${errors[@]}" --depth-edge 0.02 --depth-edge-px 2
run plan "${errors[@]}" --depth-edge 0.02 --depth-edge-nearest
run plan "${errors[@]}" --depth-edge 0.02 --depth-edge-nearest --tsdf-bound
run plan "${errors[@]}" --depth-edge 0.02 --depth-edge-nearest --tsdf-bound --sites edge,frontier,return
run plan "${common[@]}" --map known --checker esdf --planner RRTConnect+chomp
run plan "${common[@]}" --map known --checker esdf --planner RRTConnect+chomp --range 0.5
run plan "${common[@]}" --map known --checker esdf,occupancy --planner RRTConnect
run plan "${common[@]}" --map perceived --checker esdf,occupancy --planner RRTConnect --per-family "$occupancy_per_family"
