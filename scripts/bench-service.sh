#!/usr/bin/env bash
# Runs the service benchmark (docs/benchmarks.md "Service benchmark") on synthetic:room and, when present, on
# Replica at 5 and 2 cm; one JSON object per line in bench-results/service.jsonl.
# Usage: scripts/bench-service.sh [REPLICA_DIR]   (default ../shared/data/replica_office0)
set -euo pipefail
cd "$(dirname "$0")/.."
replica=${1:-../shared/data/replica_office0}
bench=build/bin/clearance-bench
[ -x "$bench" ] && [ -x build/bin/clearanced ] || { echo "build first: scripts/test.sh or cmake --build build" >&2; exit 1; }
mkdir -p bench-results
out=bench-results/service.jsonl
: > "$out"
run() { echo "+ clearance-bench service $*" >&2; "$bench" service "$@" --json >> "$out"; }
run --dataset synthetic:room --voxel-size 0.05
if [ -d "$replica" ]; then
  run --dataset "replica:$replica" --voxel-size 0.05
  run --dataset "replica:$replica" --voxel-size 0.02
else
  echo "no Replica data at $replica: synthetic scene only" >&2
fi
echo "wrote $out" >&2
