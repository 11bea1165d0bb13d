#!/bin/bash
# make test-sanitize (issue 16, item 2): the workspace built with sanitizers in a workspace of
# its own, build/sanitize/<kind>/ (catkin_ws/ is untouched), and the whole test suite run on it.
#   asan  AddressSanitizer + UndefinedBehaviorSanitizer (+ LeakSanitizer): every test
#   tsan  ThreadSanitizer: the nodelets' threading (the rostests, whose nodelets run threads)
# Each process that hits an error writes a report file under build/sanitize/<kind>/reports/,
# and those files are the result: sanitizer_errors
# in build/bench/reliability.json counts them (tools/sanitizer_reports.py), and a test that
# failed is listed beside them. Exits non-zero when a report was written or a test failed.
# Usage: tools/sanitize.sh asan|tsan [catkin targets that run tests: run_tests (all, the default),
#        run_tests_marvis_tracking_gtest, run_tests_marvis_render_gtest_test_compositing, ...]
set -uo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
kind=${1:-asan}
targets=("${@:2}")
[ ${#targets[@]} -gt 0 ] || targets=(run_tests)
case "$kind" in
  asan)
    flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
    runtime=$(gcc -print-file-name=libasan.so)
    ;;
  tsan)
    flags="-fsanitize=thread -fno-omit-frame-pointer"
    runtime=$(gcc -print-file-name=libtsan.so)
    ;;
  *) echo "tools/sanitize.sh: unknown sanitizer '$kind' (asan or tsan)" >&2; exit 2 ;;
esac
[ -f "$runtime" ] || { echo "tools/sanitize.sh: $kind runtime missing ($runtime): make deps" >&2; exit 2; }
ws=$top/build/sanitize/$kind
reports=$ws/reports
suppressions=$top/tools/sanitizers
mkdir -p "$ws/logs"
rm -rf "$reports" && mkdir -p "$reports"

set +u
MARVIS_ENV_ONLY=1 source "$top/tools/ros_env.sh"
set -u
data=$("$top/tools/data_dir.sh") || exit 2
# RelWithDebInfo: reports with file and line; -O1 keeps the tests' timing within reach.
build() {
  flock /tmp/marvis-build.lock catkin_make -C "$top/catkin_ws" --build "$ws/build" \
    -DCATKIN_DEVEL_PREFIX="$ws/devel" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" \
    -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_C_FLAGS="$flags" \
    -DCMAKE_EXE_LINKER_FLAGS="$flags" -DCMAKE_SHARED_LINKER_FLAGS="$flags" \
    -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=ON -DMARVIS_SHARED_DATA="$data" "$@"
}
echo "test-sanitize ($kind): building build/sanitize/$kind (log: build/sanitize/$kind/logs/build.log)"
if ! build all tests -j2 > "$ws/logs/build.log" 2>&1; then
  tail -n 30 "$ws/logs/build.log" >&2
  echo "test-sanitize ($kind): the build failed" >&2
  exit 2
fi

# Our programs and tests are instrumented and bring the runtime themselves. The nodelets run in
# Debian's nodelet manager, which is not: roslaunch finds this workspace's nodelet executable
# first, a wrapper that preloads the runtime into it. Python, rostest and the shell stay as
# they are. Reports go to files, the tests' own output stays clean.
# With it, keep_loaded.so: the nodelets' libraries stay loaded to the end, so that the leak
# report at exit can name their frames.
mkdir -p "$ws/devel/lib/nodelet"
gcc -shared -fPIC -O2 -o "$ws/keep_loaded.so" "$suppressions/keep_loaded.c" || exit 2
cat > "$ws/devel/lib/nodelet/nodelet" <<WRAPPER
#!/bin/sh
# tools/sanitize.sh: Debian's nodelet with the $kind runtime preloaded.
LD_PRELOAD="$runtime $ws/keep_loaded.so" exec /usr/lib/nodelet/nodelet "\$@"
WRAPPER
chmod +x "$ws/devel/lib/nodelet/nodelet"
common="log_path=$reports/$kind:log_exe_name=1"
export ASAN_OPTIONS="$common:detect_leaks=1:halt_on_error=1:detect_odr_violation=0"
export LSAN_OPTIONS="suppressions=$suppressions/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="$common:print_stacktrace=1:halt_on_error=1:suppressions=$suppressions/ubsan.supp"
export TSAN_OPTIONS="$common:halt_on_error=0:second_deadlock_stack=1:suppressions=$suppressions/tsan.supp"
set +u
source "$ws/devel/setup.bash"
set -u
rm -rf "$ws/build/test_results"
echo "test-sanitize ($kind): running the tests (log: build/sanitize/$kind/logs/tests.log)"
start=$(date +%s)
# With every setting again: catkin_make given none would point the devel space back at catkin_ws/devel.
build "${targets[@]}" -j1 > "$ws/logs/tests.log" 2>&1
echo "test-sanitize ($kind): tests took $(( $(date +%s) - start )) s"
/usr/bin/python3 "$top/tools/sanitizer_reports.py" --kind "$kind" --reports "$reports" \
  --results "$ws/build/test_results" --summary "$top/build/bench/reliability.json" --targets "${targets[*]}"
