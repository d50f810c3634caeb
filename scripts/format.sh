#!/usr/bin/env bash
# Formats every C++ file git tracks with clang-format and .clang-format; --check only reports the
# files that are not formatted (non-zero exit; scripts/test.sh runs it first).
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.cc' '*.h')
if [ "${1:-}" = "--check" ]; then
  bad=()
  for f in "${files[@]}"; do
    clang-format --dry-run -Werror "$f" > /dev/null 2>&1 || bad+=("$f")
  done
  if [ ${#bad[@]} -gt 0 ]; then
    echo "format: ${#bad[@]} of ${#files[@]} files are not clang-formatted (run scripts/format.sh):"
    printf '  %s\n' "${bad[@]}"
    exit 1
  fi
  echo "format: ${#files[@]} files clang-formatted"
  exit 0
fi
clang-format -i "${files[@]}"
echo "format: ${#files[@]} files formatted"
