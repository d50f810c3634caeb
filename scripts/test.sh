#!/usr/bin/env bash
# Installs what is missing (Chromium too, for the viewer's browser test), builds, and runs the
# whole test suite with ctest (the fuzz targets' seeds and regression inputs among it), then the
# snapshot and server suites (the mapping thread, snapshots, the query and planning threads, the
# daemon) under ThreadSanitizer; in between, it installs the libraries into a temporary prefix
# and builds a program against them with find_package(clearance) (scripts/consumer-test.sh).
# With CLEARANCE_SANITIZERS=1 (the default in CI, CI=true), also: the whole suite under
# AddressSanitizer + UndefinedBehaviorSanitizer (the clang-14 build of scripts/sanitizer-build.sh;
# the few heaviest tests run a share of their cases there, see kUnderSanitizer in
# tests/support/test_support.h), then every fuzz target for FUZZ_SECONDS (default 10). In CI the
# Release build is clang-14's too (it builds in about 60 % of gcc's time), so that the whole run
# stays within 30 minutes on 2 cores; the ThreadSanitizer build stays gcc's.
# Exits non-zero on any failure. Usage: scripts/test.sh [extra ctest args]
#   CLEARANCE_SKIP_TSAN=1 skips the ThreadSanitizer pass.
set -euo pipefail
cd "$(dirname "$0")/.."
started=$(date +%s)
# A phase's heading, with the minutes since the start (CI's whole run should stay within 30).
phase() { echo "== [$(( ($(date +%s) - started) / 60 )) min $(( ($(date +%s) - started) % 60 )) s] $* =="; }

bash scripts/install-deps.sh
sanitizers=${CLEARANCE_SANITIZERS:-0}
release_compilers=()
if [ "${CI:-}" = true ]; then
  sanitizers=${CLEARANCE_SANITIZERS:-1}
  bash scripts/install-deps.sh --fuzz
  release_compilers=(-DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14)
fi
# The viewer's browser test needs Chromium; where it cannot be installed, that test skips, saying so.
bash scripts/install-deps.sh --browser || echo "test.sh: Chromium could not be installed: Viewer.* will skip"
bash scripts/format.sh --check
phase "Build (${BUILD_TYPE:-Release})"
BUILD_DIR=${BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=${BUILD_TYPE:-Release} "${release_compilers[@]}" ${CMAKE_ARGS:-} \
  > "$BUILD_DIR.configure.log" 2>&1 \
  || { cat "$BUILD_DIR.configure.log"; exit 1; }
cmake --build "$BUILD_DIR" -j "${JOBS:-2}"
phase "The whole suite (ctest)"
(cd "$BUILD_DIR" && ctest --output-on-failure -j "${JOBS:-2}" "$@")
phase "The installed package: a program outside the tree built with find_package(clearance)"
bash scripts/consumer-test.sh "$BUILD_DIR"

if [ "$sanitizers" = 1 ]; then
  phase "AddressSanitizer + UndefinedBehaviorSanitizer: the whole suite, then every fuzz target"
  bash scripts/sanitizer-build.sh build-asan
  phase "The whole suite under AddressSanitizer + UndefinedBehaviorSanitizer"
  # Leak checking is off: gRPC and protobuf keep process-lifetime allocations by design.
  (cd build-asan && ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
     ctest --output-on-failure --timeout 1200 -j "${JOBS:-2}" "$@")
  phase "Fuzzing"
  FUZZ_BUILD_DIR=build-asan bash scripts/fuzz.sh "${FUZZ_SECONDS:-10}"
fi

if [ "${CLEARANCE_SKIP_TSAN:-0}" != 1 ]; then
  targets=(snapshot_tests server_tests)
  tests="SnapshotStore|MapSnapshot|Service|HostileInput|Convert|DaemonConfig|Daemon|PlanningService[A-Za-z]*|OmplAdapter|Background"
  phase "ThreadSanitizer: ${tests}"
  cmake -S . -B build-tsan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=gcc -DCMAKE_CXX_COMPILER=g++ \
    -DCLEARANCE_TSAN=ON -DCLEARANCE_NATIVE=OFF \
    -DCLEARANCE_BUILD_BENCH=OFF > build-tsan.configure.log 2>&1 || { cat build-tsan.configure.log; exit 1; }
  cmake --build build-tsan -j "${JOBS:-2}" --target "${targets[@]}"
  phase "ThreadSanitizer: the tests"
  # Debian's gRPC, protobuf and Abseil are not built with ThreadSanitizer, so their own
  # synchronisation is invisible to it: the interceptors they call (memmove, ...) are ignored,
  # and so is the one false race that follows from it (a status message's string that gRPC's
  # internal thread copies out of an absl::Cord before the completion queue hands it over).
  # Every access from clearance's own code is still checked.
  supp="$PWD/build-tsan/tsan.supp"
  { ldd build-tsan/bin/server_tests build-tsan/bin/snapshot_tests |
      awk '/libabsl|libgrpc|libgpr|libprotobuf|libupb|libaddress_sorting|libre2|libcares|libssl|libcrypto|libz\./ {print "called_from_lib:" $1}' |
      sort -u
    echo "race:CopyCordToString"; } > "$supp"
  (cd build-tsan && TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$supp" \
     ctest --output-on-failure -j "${JOBS:-2}" -R "^(${tests})\.")
fi
phase "Done"
