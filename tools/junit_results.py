#!/usr/bin/env python3
"""The test cases in a folder of JUnit XML files (catkin's GoogleTest and rostest results),
read from the files themselves: catkin_test_results adds up the 'tests' attributes of nested
suites, which counts every GoogleTest case twice. Used by tools/test_summary.sh and
tools/sanitizer_reports.py. Run as a script: prints each failure (with why, as the test said it)
to stderr and 'passed failed skipped' to stdout."""
import pathlib
import sys
import xml.etree.ElementTree as ET


def read(folder):
    """(passed, failed, skipped): failed lists (name, lines saying why) per failed case or
    unreadable file (an unreadable result file is a failure)."""
    passed, failed, skipped = 0, [], 0
    for path in sorted(pathlib.Path(folder).rglob("*.xml")):
        where = f"{path.parent.name}/{path.name}"
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError:
            failed.append((f"{where} (unreadable)", []))
            continue
        for case in root.iter("testcase"):
            problem = case.find("failure") if case.find("failure") is not None else case.find("error")
            if problem is not None:
                failed.append((f"{where}: {case.get('classname')}.{case.get('name')}", why(problem, root)))
            elif case.find("skipped") is not None or case.get("status") == "notrun":
                skipped += 1
            else:
                passed += 1
    return passed, failed, skipped


def why(problem, root):
    """The assertion's last lines and the test's own figures (rostest scripts print a line that
    starts with their name), so that a CI log explains itself."""
    lines = (problem.get("message") or problem.text or "").strip().splitlines()[-3:]
    out = root.find("system-out")
    lines += [line for line in ((out.text or "") if out is not None else "").splitlines() if line.startswith("check_")]
    return [line[:300] for line in lines]


if __name__ == "__main__":
    passed, failed, skipped = read(sys.argv[1])
    for name, lines in failed:
        print(f"FAILED: {name}", file=sys.stderr)
        for line in lines:
            print(f"    {line}", file=sys.stderr)
    print(passed, len(failed), skipped)
