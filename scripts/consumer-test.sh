#!/usr/bin/env bash
# Installs the build tree's libraries into a temporary prefix and builds and runs
# tests/consumer (a program outside the tree that uses find_package(clearance)).
# Usage: scripts/consumer-test.sh [BUILD_DIR]   (default build)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
cmake -S tests/consumer -B "$work/build" -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release \
  > "$work/configure.log" 2>&1 || { cat "$work/configure.log"; exit 1; }
cmake --build "$work/build" > "$work/build.log" 2>&1 || { cat "$work/build.log"; exit 1; }
"$work/build/consumer"
echo "consumer-test: find_package(clearance) from $(grep -c Installing "$work/install.log") installed files: ok"
