#!/bin/bash
# Reads the catkin test results (GoogleTest and rostest XML), prints the failures and the
# closing line 'N passed, N failed', and exits non-zero when anything failed or no test ran.
set -uo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
results="$top/catkin_ws/build/test_results"
export PATH=/usr/bin:/bin:$PATH
out=$(catkin_test_results --verbose "$results" 2>&1)
rc=$?
summary=$(printf '%s\n' "$out" | grep -E '^Summary:' | tail -n 1)
tests=$(sed -nE 's/.*Summary: ([0-9]+) tests.*/\1/p' <<<"$summary")
errors=$(sed -nE 's/.* ([0-9]+) errors.*/\1/p' <<<"$summary")
failures=$(sed -nE 's/.* ([0-9]+) failures.*/\1/p' <<<"$summary")
skipped=$(sed -nE 's/.* ([0-9]+) skipped.*/\1/p' <<<"$summary")
tests=${tests:-0}; errors=${errors:-0}; failures=${failures:-0}; skipped=${skipped:-0}
printf '%s\n' "$out" | grep -vE '^Summary:' | grep -E 'FAIL|ERROR|error|failure' | head -n 40
failed=$((errors + failures))
# Every test binary or rostest that never wrote a result counts as a failure too.
missing=$(grep -l -E 'MISSING-RESULT|missing_result|no test results' -r "$results" 2>/dev/null | wc -l)
failed=$((failed + missing))
passed=$((tests - errors - failures - skipped))
echo "$summary"
mkdir -p "$top/build"
echo "$passed passed, $failed failed" | tee "$top/build/test-summary.txt"
if ((rc != 0 || failed > 0 || tests == 0)); then exit 1; fi
exit 0
