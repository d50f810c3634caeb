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
# The default map, the search asking 1.25 cm for half the budget and then 1 cm on the same trees
# (PlanRequest::preferred_margin_m): the larger margin wherever the scene leaves room for it.
run plan "${common[@]}" --map perceived --checker esdf --planner RRTConnect+chomp --preferred-margin 0.0125
# The maps' distance errors near the primitives, by region (no planning), on 10 problems per
# family: the default sites (edge, frontier, return), without the returns, and crossings only.
errors=("${common[@]}" --map perceived --map-errors --per-family 10)
run plan "${errors[@]}"
run plan "${errors[@]}" --sites edge,frontier
run plan "${errors[@]}" --plain-sites
run plan "${common[@]}" --map known --checker esdf --planner RRTConnect+chomp
run plan "${common[@]}" --map known --checker esdf --planner RRTConnect+chomp --range 0.5
run plan "${common[@]}" --map known --checker esdf,occupancy --planner RRTConnect
run plan "${common[@]}" --map perceived --checker esdf,occupancy --planner RRTConnect --per-family "$occupancy_per_family"
