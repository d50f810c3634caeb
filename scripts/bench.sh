#!/usr/bin/env bash
# Runs the mapping benchmark matrix and writes one JSON object per line to
# bench-results/tsdf.jsonl, then prints a Markdown table of it (the table in docs/benchmarks.md).
# Usage: scripts/bench.sh [REPLICA_DIR]   (default ../shared/data/replica_office0)
set -euo pipefail
cd "$(dirname "$0")/.."
replica=${1:-../shared/data/replica_office0}
bench=build/bin/clearance-bench
[ -x "$bench" ] || { echo "build first: scripts/test.sh or cmake --build build" >&2; exit 1; }
mkdir -p bench-results
out=bench-results/tsdf.jsonl
: > "$out"
run() { echo "+ clearance-bench tsdf $*" >&2; "$bench" tsdf "$@" --json >> "$out"; }

if [ -d "$replica" ]; then
  for voxel in 0.05 0.02; do
    for threads in 1 2; do
      run --dataset "replica:$replica" --voxel-size $voxel --integrator projective --threads $threads --repeat 20
      run --dataset "replica:$replica" --voxel-size $voxel --integrator merged --threads $threads --repeat 5
      run --dataset "replica:$replica" --voxel-size $voxel --integrator fast --threads $threads --repeat 5
      run --dataset "replica:$replica" --voxel-size $voxel --integrator simple --threads $threads --repeat 1
    done
    run --dataset "replica:$replica" --voxel-size $voxel --integrator octomap --repeat 1
    run --dataset "replica:$replica" --voxel-size $voxel --integrator octomap --octomap-discretize --repeat 1
  done
else
  echo "no Replica data at $replica: synthetic scene only" >&2
fi
for integrator in projective merged fast; do
  run --dataset synthetic:room --voxel-size 0.05 --integrator $integrator --repeat 3 --render-threads 2
done
run --dataset synthetic:room --voxel-size 0.05 --integrator octomap --octomap-discretize --repeat 1 --render-threads 2

python3 - "$out" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
print("| dataset | voxel | integrator | threads | ms/frame | p95 ms | Mpoints/s | blocks | MiB | mesh acc cm | completion cm |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for r in rows:
    name = r["dataset"].split(":")[0] + (":" + r["dataset"].split("/")[-1] if "/" in r["dataset"] else ":" + r["dataset"].split(":")[1])
    octo = r["integrator"] == "octomap"
    integ = ("octomap (discretized)" if r.get("octomap_discretize") else "octomap") if octo else r["integrator"]
    ms = r["octomap_ms_per_frame"] if octo else r["tsdf_ms_per_frame"]
    p95 = r["octomap_ms_per_frame_p95"] if octo else r["tsdf_ms_per_frame_p95"]
    mib = (r["octomap_bytes"] if octo else r["tsdf_bytes"]) / 2**20
    f = lambda k: ("%.2f" % r[k]) if r.get(k) is not None else "–"
    print(f"| {name} | {r['voxel_size_m']} | {integ} | {r['threads']} | {ms:.2f} | {p95:.2f} | {r['points_per_s']/1e6:.1f} | "
          f"{r.get('allocated_blocks', r.get('octomap_leaves', '–'))}{' leaves' if octo else ''} | {mib:.1f} | {f('mesh_accuracy_cm')} | {f('mesh_completion_cm')} |")
PY
