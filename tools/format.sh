#!/usr/bin/env bash
# Formats every C/C++ source with the repository's .clang-format (clang-format-14).
#   bash tools/format.sh           rewrite in place
#   bash tools/format.sh --check   list the files that do not conform, exit 1 if any
# The generated tables (model/text/tables/) are left as the generator writes them.
set -euo pipefail
cd "$(dirname "$0")/.."
CF=${CLANG_FORMAT:-clang-format-14}
mapfile -t files < <(git ls-files '*.cpp' '*.h' '*.c' '*.inc' | grep -v '^model/text/tables/')
if [[ "${1:-}" == "--check" ]]; then
  bad=0
  for f in "${files[@]}"; do
    if ! "$CF" --dry-run -Werror "$f" > /dev/null 2>&1; then echo "not formatted: $f"; bad=1; fi
  done
  ((bad == 0)) && echo "== format: ${#files[@]} files follow .clang-format"
  exit $bad
fi
"$CF" -i "${files[@]}"
