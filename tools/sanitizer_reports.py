#!/usr/bin/env python3
"""Reads what a sanitized test run left (tools/sanitize.sh): the sanitizer's report files, one
per process that hit an error, and the tests' JUnit results. Prints each report's first lines
(the error and the frames of ours in its stack), the tests that failed, a closing line, and
writes sanitizer_errors into build/bench/reliability.json's summary. Exits 1 when a report was
written or a test failed."""
import argparse
import json
import os
import pathlib
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import junit_results  # noqa: E402

# The error line of each sanitizer's report.
ERROR = re.compile(r"(ERROR: (Address|Leak|Thread)Sanitizer: .*|WARNING: ThreadSanitizer: .*|runtime error: .*)")
FRAME = re.compile(r"^\s*#\d+ 0x[0-9a-f]+ (?:in )?(.*)$", re.M)
# A frame of ours: our sources or namespace. Ours are built with -g, so always symbolized; a
# bare module+offset is not trusted (a driver dlclose'd before exit, e.g. Mesa's in the VTK
# test, has its leaks' frames attributed to whatever module maps that address later).
OURS = re.compile(r"catkin_ws/src/|marvis::|marvis_[a-z_]+::")


def read_reports(folder):
    """One entry per error in every report file: file, error line, frames of ours, and whether
    it is ours to fix (every memory or undefined-behaviour error; a leak only when a frame of
    ours allocated it: the nodelet manager's own and ROS's leaks at exit are listed apart)."""
    errors = []
    for path in sorted(pathlib.Path(folder).glob("*")):
        text = path.read_text(errors="replace")
        for block in re.split(r"\n(?=={20,}|\S+:\d+:\d+: runtime error)", text):
            m = ERROR.search(block)
            if not m:
                continue
            frames = [f.strip() for f in FRAME.findall(block)]
            ours = [f for f in frames if OURS.search(f)][:4]
            line = m.group(1)
            if "runtime error" in line:  # UBSan: the location leads the line
                where = block[:m.start()].strip().splitlines()
                ours = where[-1:] + ours
            leak = "LeakSanitizer" in line
            errors.append({"file": path.name, "error": line[:200], "ours": ours, "top": frames[:3],
                           "counts": not leak or bool(ours)})
    return errors


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--kind", required=True)
    ap.add_argument("--reports", required=True)
    ap.add_argument("--results", required=True)
    ap.add_argument("--summary", help="reliability.json to put sanitizer_errors into")
    ap.add_argument("--targets", default="run_tests", help="the catkin targets that ran the tests")
    args = ap.parse_args()

    reports = read_reports(args.reports)
    errors = [r for r in reports if r["counts"]]
    outside = [r for r in reports if not r["counts"]]
    passed, failed, _ = junit_results.read(args.results)
    failed = [name for name, _ in failed]
    for r in errors:
        print(f"{args.kind} report {r['file']}: {r['error']}")
        for frame in r["ours"] or r["top"]:
            print(f"    {frame[:200]}")
    for r in outside:
        print(f"{args.kind} report outside MARVIS (not counted) {r['file']}: {r['error']}")
        for frame in r["top"]:
            print(f"    {frame[:200]}")
    for name in failed:
        print(f"FAILED under {args.kind}: {name}")
    print(f"test-sanitize ({args.kind}): {len(errors)} sanitizer errors ({len(outside)} leaks outside MARVIS); "
          f"{passed} passed, {len(failed)} failed")

    if args.summary:
        path = os.path.abspath(args.summary)
        report = json.load(open(path)) if os.path.exists(path) else {}
        report.setdefault("sanitizers", {})[args.kind] = {
            "errors": len(errors), "leaks_outside": len(outside), "tests_passed": passed,
            "tests_failed": len(failed), "failed": failed, "reports": reports, "targets": args.targets,
            "how": "tools/sanitize.sh %s: the workspace built with the sanitizer, every test run with its "
                   "runtime preloaded; errors counted from the report files" % args.kind}
        runs = report["sanitizers"]
        summary = report.setdefault("summary", {})
        summary["sanitizer_errors"] = sum(r["errors"] for r in runs.values())
        summary["sanitizers_run"] = ",".join("%s (%s)" % (k, runs[k]["targets"]) for k in sorted(runs))
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            json.dump(report, f, indent=2, sort_keys=True)
            f.write("\n")
    return 1 if errors or failed or passed == 0 else 0


if __name__ == "__main__":
    sys.exit(main())
