#!/usr/bin/env bash
# Configures (once) and builds the clang-14 build with AddressSanitizer and UndefinedBehavior-
# Sanitizer in DIR (default build-asan): every library, test and tool (not clearance-bench, which
# no test runs), with the fuzz targets as libFuzzer programs. scripts/test.sh runs the whole suite in it (in CI); scripts/fuzz.sh fuzzes
# with it. Usage: scripts/sanitizer-build.sh [DIR] [TARGET ...]
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build-asan}
shift || true
bash scripts/install-deps.sh --fuzz
if [ ! -f "$dir/CMakeCache.txt" ]; then
  # -O2 (not -O1): the suite's heaviest tests run 2–3× faster; reports keep their line numbers
  # (-g1, frame pointers).
  CC=clang-14 CXX=clang++-14 cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS=-O2 \
    -DCLEARANCE_SANITIZE=address,undefined -DCLEARANCE_FUZZ=ON -DCLEARANCE_BUILD_BENCH=OFF > "$dir.configure.log" 2>&1 \
    || { cat "$dir.configure.log"; exit 1; }
fi
if [ $# -gt 0 ]; then
  cmake --build "$dir" -j "${JOBS:-2}" --target "$@"
else
  cmake --build "$dir" -j "${JOBS:-2}"
fi
