#!/usr/bin/env bash
# A GoogleTest filter that cannot match less than it claims. Each argument after the
# test binary is PATTERN>=N: the pattern (GoogleTest filter syntax, no ':') must match
# at least N tests of the binary (--gtest_list_tests, no test is run). On success the
# joined filter (PATTERN:PATTERN:...) is printed on stdout for --gtest_filter; any
# pattern matching fewer tests than its minimum fails (exit 1, the counts on stderr),
# so a renamed suite or test cannot silently drop out of a filtered step.
#   tools/gtest_filter.sh BINARY 'Session.*>=7' 'All/SessionGolden.*tiny*>=24' ...
set -euo pipefail
(($# >= 2)) || {
  echo "usage: gtest_filter.sh BINARY 'PATTERN>=N'..." >&2
  exit 2
}
bin=$1
shift
[[ -x $bin ]] || {
  echo "gtest_filter.sh: $bin is not an executable" >&2
  exit 2
}

# Tests matched by a filter: the indented lines of --gtest_list_tests (the others name
# the suites).
count() {
  local list
  list=$("$bin" --gtest_list_tests --gtest_filter="$1") || {
    echo "gtest_filter.sh: $bin --gtest_list_tests failed" >&2
    exit 2
  }
  grep -c '^  ' <<< "$list" || true
}

fail=0
patterns=()
for spec in "$@"; do
  [[ $spec == *'>='* ]] || {
    echo "gtest_filter.sh: '$spec' is not PATTERN>=N" >&2
    exit 2
  }
  pat=${spec%'>='*}
  min=${spec##*'>='}
  [[ -n $pat && $pat != *:* && $min =~ ^[0-9]+$ ]] || {
    echo "gtest_filter.sh: '$spec' is not PATTERN>=N (one pattern, N a count)" >&2
    exit 2
  }
  n=$(count "$pat")
  if ((n < min)); then
    echo "gtest_filter.sh: '$pat' matches $n tests, expected at least $min" >&2
    fail=1
  else
    echo "gtest_filter.sh: '$pat' matches $n tests (at least $min)" >&2
  fi
  patterns+=("$pat")
done
((fail == 0)) || exit 1
(
  IFS=:
  echo "${patterns[*]}"
)
