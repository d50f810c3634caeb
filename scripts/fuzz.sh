#!/usr/bin/env bash
# Builds the libFuzzer targets in the sanitizer build (scripts/sanitizer-build.sh: clang-14,
# AddressSanitizer and UndefinedBehaviorSanitizer on) and runs each for SECONDS (default 60),
# starting from generated seeds and the committed regression inputs. Prints executions per second and corpus size per target; a crash stops the
# script, leaving the input under fuzz-out/<target>/ (copy it to tests/fuzz/regressions/<target>/
# once fixed). Usage: scripts/fuzz.sh [SECONDS] [TARGET ...]
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH=${1:-60}
shift || true
TARGETS=("$@")
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=(png ply map_file robot mbm rpc)

BUILD_DIR=${FUZZ_BUILD_DIR:-build-asan}
bash scripts/sanitizer-build.sh "$BUILD_DIR" clearance-fuzz-seeds $(printf '%s_fuzz ' "${TARGETS[@]}")
"$BUILD_DIR/bin/clearance-fuzz-seeds" "$BUILD_DIR/fuzz-seeds" > /dev/null

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
mkdir -p fuzz-out
for t in "${TARGETS[@]}"; do
  corpus="fuzz-corpus/$t"
  mkdir -p "$corpus" "fuzz-out/$t"
  inputs=("$corpus" "$BUILD_DIR/fuzz-seeds/$t")
  [ -d "tests/fuzz/regressions/$t" ] && inputs+=("tests/fuzz/regressions/$t")
  log="fuzz-out/$t.log"
  if ! "$BUILD_DIR/bin/${t}_fuzz" -max_total_time="$SECONDS_EACH" -timeout=10 -rss_limit_mb=4096 -max_len=65536 \
       -artifact_prefix="fuzz-out/$t/" -print_final_stats=1 "${inputs[@]}" > "$log" 2>&1; then
    tail -40 "$log"
    echo "fuzz: $t FAILED (input in fuzz-out/$t/)"
    exit 1
  fi
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  speed=$(grep -o 'exec/s: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo 0)
  echo "fuzz: $t ok: $runs runs in ${SECONDS_EACH} s (~$speed exec/s), corpus $(ls "$corpus" | wc -l) inputs"
done
