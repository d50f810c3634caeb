#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite with ctest; then builds the
# concurrency test with ThreadSanitizer and runs it. Exits non-zero on any failure.
# Usage: scripts/test.sh [extra ctest args]     (CLEARANCE_SKIP_TSAN=1 skips the TSAN pass)
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/install-deps.sh
BUILD_DIR=${BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=${BUILD_TYPE:-Release} ${CMAKE_ARGS:-} > "$BUILD_DIR.configure.log" 2>&1 \
  || { cat "$BUILD_DIR.configure.log"; exit 1; }
cmake --build "$BUILD_DIR" -j "${JOBS:-2}"
(cd "$BUILD_DIR" && ctest --output-on-failure -j "${JOBS:-2}" "$@")

if [ "${CLEARANCE_SKIP_TSAN:-0}" != 1 ]; then
  echo "== ThreadSanitizer: snapshots under concurrent readers =="
  cmake -S . -B build-tsan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCLEARANCE_TSAN=ON -DCLEARANCE_NATIVE=OFF \
    > build-tsan.configure.log 2>&1 || { cat build-tsan.configure.log; exit 1; }
  cmake --build build-tsan -j "${JOBS:-2}" --target snapshot_tests
  (cd build-tsan && TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1" \
     ctest --output-on-failure -R "^(SnapshotStore|MapSnapshot)\.")
fi
