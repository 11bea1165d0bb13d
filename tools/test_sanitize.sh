#!/bin/bash
# make test-sanitize: the workspace built with GCC's AddressSanitizer and UndefinedBehaviorSanitizer
# in a build of its own (catkin_ws/build_asan, devel_asan), then every GoogleTest (the unit tests
# and the fuzz corpora's replays) run under them. A test fails on a failed expectation or on any
# sanitizer report (halt on the first); leaks count as reports (tools/lsan-suppressions.txt
# names the few inside Debian's libraries). The figures go into build/bench/reliability.json
# (sanitize, and sanitizer_tests, sanitizer_errors in summary); ends with "N passed, N failed".
#
# Usage: tools/test_sanitize.sh [test-name-pattern]   (default: every test_* and fuzz_*)
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
set +u
source "$top/tools/ros_env.sh"
set -u
pattern=${1:-}
data=$("$top/tools/data_dir.sh")
ws=$top/catkin_ws
out=$top/build/sanitize
mkdir -p "$out" "$top/build/bench"

echo "test-sanitize: building the workspace's tests with ASan + UBSan (catkin_ws/build_asan; log: build/sanitize/build.log)"
flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g1"
cd "$ws"
flock /tmp/marvis-build.lock catkin_make -j2 --build build_asan -DCATKIN_DEVEL_PREFIX="$ws/devel_asan" \
  -DCMAKE_BUILD_TYPE=Release -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=ON \
  -DMARVIS_SHARED_DATA="$data" "-DCMAKE_C_FLAGS=$flags" "-DCMAKE_CXX_FLAGS=$flags" \
  "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined" "-DCMAKE_SHARED_LINKER_FLAGS=-fsanitize=address,undefined" \
  tests > "$out/build.log" 2>&1 || { tail -30 "$out/build.log" >&2; echo "test-sanitize: the build failed" >&2; exit 1; }
cd "$top"

export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:halt_on_error=1
export LSAN_OPTIONS=suppressions=$top/tools/lsan-suppressions.txt
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
passed=0 failed=0 reports=0
results=()
for binary in "$ws"/devel_asan/lib/*/test_* "$ws"/devel_asan/lib/*/fuzz_*; do
  [[ -x $binary && ! -d $binary ]] || continue
  name=$(basename "$binary")
  [[ -n $pattern && $name != *$pattern* ]] && continue
  log=$out/$name.log
  start=$(date +%s)
  status=0
  (cd "$out" && timeout 1800 "$binary") > "$log" 2>&1 || status=$?
  found=$(grep -cE "ERROR: (AddressSanitizer|LeakSanitizer)|runtime error:" "$log" || true)
  seconds=$(($(date +%s) - start))
  if ((status == 0 && found == 0)); then
    passed=$((passed + 1)); verdict=passed
  else
    failed=$((failed + 1)); verdict=failed
    echo "test-sanitize: $name FAILED (exit $status, $found sanitizer reports; log: build/sanitize/$name.log)"
  fi
  reports=$((reports + found))
  results+=("$name $verdict $status $found $seconds")
done

printf '%s\n' "${results[@]}" | /usr/bin/python3 -c '
import json, os, sys
out = sys.argv[1]
report = json.load(open(out)) if os.path.exists(out) else {}
rows = {}
for line in sys.stdin:
    if not line.strip():
        continue
    name, verdict, status, found, seconds = line.split()
    rows[name] = {"verdict": verdict, "exit": int(status), "sanitizer_reports": int(found), "seconds": int(seconds)}
san = report.setdefault("sanitize", {})
san["how"] = "tools/test_sanitize.sh (make test-sanitize): GCC ASan + UBSan, every GoogleTest of the workspace"
san.setdefault("tests", {}).update(rows)
every = san["tests"]
summary = report.setdefault("summary", {})
summary["sanitizer_tests"] = len(every)
summary["sanitizer_errors"] = sum(r["sanitizer_reports"] for r in every.values())
summary["sanitizer_tests_failed"] = sum(r["verdict"] != "passed" for r in every.values())
json.dump(report, open(out, "w"), indent=2, sort_keys=True)
' "$top/build/bench/reliability.json"
echo "test-sanitize: $reports sanitizer reports"
echo "$passed passed, $failed failed"
((failed == 0))
