#!/usr/bin/env bash
# ctest gtest_filter_selftest: tools/gtest_filter.sh refuses a pattern that matches
# fewer tests than stated, even when the other patterns match plenty (the old TSan
# filter All/SessionGolden.*tiny* matched none of the numbered names), and passes a
# pattern that matches enough.
#   tools/gtest_filter_selftest.sh TEST_BINARY
set -uo pipefail
here=$(dirname "$0")
bin=$1
out=$(bash "$here/gtest_filter.sh" "$bin" 'Session.*>=1' 'All/SessionGolden.MatchesReference/0>=1' 2>&1)
rc=$?
if ((rc != 1)); then
  echo "FAIL: a pattern matching no test was accepted (exit $rc): $out"
  exit 1
fi
grep -q "'All/SessionGolden.MatchesReference/0' matches 0 tests, expected at least 1" <<< "$out" || {
  echo "FAIL: the refusal does not name the pattern and its count: $out"
  exit 1
}
out=$(bash "$here/gtest_filter.sh" "$bin" 'Session.*>=100000' 2>&1) && {
  echo "FAIL: a pattern matching fewer than its minimum was accepted: $out"
  exit 1
}
filter=$(bash "$here/gtest_filter.sh" "$bin" 'Session.*>=1' '*Thread*>=1' 2> /dev/null) || {
  echo "FAIL: patterns matching enough tests were refused"
  exit 1
}
[[ $filter == 'Session.*:*Thread*' ]] || {
  echo "FAIL: joined filter '$filter'"
  exit 1
}
echo "gtest_filter.sh: refuses short matches, joins good ones"
