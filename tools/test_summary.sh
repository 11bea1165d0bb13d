#!/bin/bash
# Reads the catkin test results (GoogleTest and rostest XML), prints the failures and the
# closing line 'N passed, N failed', and exits non-zero when anything failed or no test ran.
# Test cases are counted from the XML files themselves: catkin_test_results adds up the
# 'tests' attributes of nested suites, which counts every GoogleTest case twice.
set -uo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
results="$top/catkin_ws/build/test_results"
export PATH=/usr/bin:/bin:$PATH
catkin_test_results --verbose "$results" > "$top/build/logs/test_results.txt" 2>&1
rc=$?
grep -E 'FAIL|ERROR|failure message|error message' "$top/build/logs/test_results.txt" | head -n 40
counts=$(/usr/bin/python3 - "$results" <<'PY'
import pathlib, sys, xml.etree.ElementTree as ET
passed = failed = skipped = 0
for path in sorted(pathlib.Path(sys.argv[1]).rglob("*.xml")):
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError:
        failed += 1  # an unreadable result file is a failure
        print(f"unreadable test result: {path}", file=sys.stderr)
        continue
    for case in root.iter("testcase"):
        problem = case.find("failure") if case.find("failure") is not None else case.find("error")
        if problem is not None:
            failed += 1
            print(f"FAILED: {path.parent.name}/{path.name}: {case.get('classname')}.{case.get('name')}", file=sys.stderr)
            # Why, as the test said it: the assertion's last line and the test's own figures
            # (rostest scripts print a line that starts with their name), so a CI log explains itself.
            why = (problem.get("message") or problem.text or "").strip().splitlines()
            for line in why[-3:]:
                print(f"    {line[:300]}", file=sys.stderr)
            out = root.find("system-out")
            for line in (out.text or "").splitlines() if out is not None else []:
                if line.startswith("check_"):
                    print(f"    {line[:300]}", file=sys.stderr)
        elif case.find("skipped") is not None or case.get("status") == "notrun":
            skipped += 1
        else:
            passed += 1
print(passed, failed, skipped)
PY
)
read -r passed failed skipped <<<"$counts"
passed=${passed:-0}; failed=${failed:-1}; skipped=${skipped:-0}
mkdir -p "$top/build"
line="$passed passed, $failed failed"
((skipped > 0)) && line="$line, $skipped skipped"
echo "$line" | tee "$top/build/test-summary.txt"
if ((rc != 0 || failed > 0 || passed == 0)); then exit 1; fi
exit 0
