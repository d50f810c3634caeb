#!/usr/bin/env bash
# Runs the ESDF and query benchmark matrix (docs/benchmarks.md "ESDF and query benchmarks") and writes one
# JSON object per line to bench-results/esdf.jsonl and bench-results/query.jsonl.
# Usage: scripts/bench-esdf.sh [REPLICA_DIR]   (default ../shared/data/replica_office0)
set -euo pipefail
cd "$(dirname "$0")/.."
replica=${1:-../shared/data/replica_office0}
bench=build/bin/clearance-bench
[ -x "$bench" ] || { echo "build first: scripts/test.sh or cmake --build build" >&2; exit 1; }
mkdir -p bench-results
: > bench-results/esdf.jsonl
: > bench-results/query.jsonl
run() { local kind=$1; shift; echo "+ clearance-bench $kind $*" >&2; "$bench" "$kind" "$@" --json >> "bench-results/$kind.jsonl"; }

datasets=()
if [ -d "$replica" ]; then
  datasets+=("replica:$replica 0.05" "replica:$replica 0.02")
else
  echo "no Replica data at $replica: synthetic scene only" >&2
fi
datasets+=("synthetic:room 0.05")
for entry in "${datasets[@]}"; do
  read -r dataset voxel <<< "$entry"
  extra=()
  [[ $dataset == synthetic:* ]] && extra=(--frames 30)
  for esdf in incremental batch quasi; do
    run esdf --dataset "$dataset" --voxel-size "$voxel" --esdf $esdf "${extra[@]}"
  done
  run query --dataset "$dataset" --voxel-size "$voxel" "${extra[@]}"
done
echo "wrote bench-results/esdf.jsonl and bench-results/query.jsonl" >&2
