#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Every C++ file of the repository (tracked, or new and not ignored) is formatted with the committed
# .clang-format (clang-format 14).
# Usage: tools/ci/check_format.sh [--fix]     (--fix rewrites the files in place)
set -euo pipefail
cd "$(dirname "$0")/../.."
fmt=$(command -v clang-format-14 || command -v clang-format || true)
[ -n "$fmt" ] || { echo "check_format: clang-format not found (Debian: clang-format)" >&2; exit 2; }
# Tracked files and new ones not yet added (not ignored): a new file is checked before its commit.
mapfile -t files < <(git ls-files --cached --others --exclude-standard '*.hpp' '*.cpp' '*.h')
if [ "${1:-}" = --fix ]; then
  "$fmt" -i --style=file "${files[@]}"
  exit 0
fi
bad=()
for f in "${files[@]}"; do
  "$fmt" --dry-run --Werror --style=file "$f" >/dev/null 2>&1 || bad+=("$f")
done
if [ ${#bad[@]} -gt 0 ]; then
  echo "check_format: ${#bad[@]} of ${#files[@]} files are not formatted (tools/ci/check_format.sh --fix):"
  printf '  %s\n' "${bad[@]}"
  "$fmt" --dry-run --style=file "${bad[0]}" 2>&1 | head -20
  exit 1
fi
echo "check_format: ${#files[@]} files formatted"
