#!/bin/bash
# Reads the catkin test results (GoogleTest and rostest XML), prints the failures and the
# closing line 'N passed, N failed', and exits non-zero when anything failed or no test ran.
# Test cases are counted from the XML files themselves (tools/junit_results.py).
set -uo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
results="$top/catkin_ws/build/test_results"
export PATH=/usr/bin:/bin:$PATH
catkin_test_results --verbose "$results" > "$top/build/logs/test_results.txt" 2>&1
rc=$?
grep -E 'FAIL|ERROR|failure message|error message' "$top/build/logs/test_results.txt" | head -n 40
counts=$(/usr/bin/python3 "$top/tools/junit_results.py" "$results")
read -r passed failed skipped <<<"$counts"
passed=${passed:-0}; failed=${failed:-1}; skipped=${skipped:-0}
mkdir -p "$top/build"
line="$passed passed, $failed failed"
((skipped > 0)) && line="$line, $skipped skipped"
echo "$line" | tee "$top/build/test-summary.txt"
if ((rc != 0 || failed > 0 || passed == 0)); then exit 1; fi
exit 0
