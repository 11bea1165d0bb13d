#!/bin/bash
# make fuzz: builds every fuzz target (marvis_add_fuzz_target, marvis_msgs/fuzz_target.h) with
# clang, libFuzzer, ASan and UBSan in a workspace build of its own (catkin_ws/build_fuzz,
# devel_fuzz), runs each for a fixed time on a corpus seeded from its committed inputs and the
# shared data, and writes the figures into build/bench/reliability.json (fuzz_*).
#
# Usage: tools/fuzz.sh [target ...]     (default: every target)
# Environment: FUZZ_SECONDS (per target, default 600), FUZZ_JOBS (parallel targets, default
#   2), FUZZ_RSS_MB (default 2048), FUZZ_MAX_LEN (bytes, default 65536).
# Crashes, hangs and out-of-memory inputs land in build/fuzz/crashes/<target>/; each one found
# is to be fixed and copied into the target's test/fuzz/corpus/<target>/, which make test replays.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
set +u
source "$top/tools/ros_env.sh"
set -u
seconds=${FUZZ_SECONDS:-600}
jobs=${FUZZ_JOBS:-2}
rss_mb=${FUZZ_RSS_MB:-2048}
max_len=${FUZZ_MAX_LEN:-65536}
data=$("$top/tools/data_dir.sh")
ws=$top/catkin_ws
out=$top/build/fuzz
mkdir -p "$out" "$top/build/bench"

for program in clang++-16 clang-16; do
  command -v "$program" >/dev/null || { echo "fuzz: $program is missing (make deps installs clang-16)" >&2; exit 1; }
done

echo "fuzz: building the fuzz targets with clang-16, libFuzzer, ASan and UBSan (catkin_ws/build_fuzz)"
sanitize="-fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
cd "$ws"
CC=clang-16 CXX=clang++-16 flock /tmp/marvis-build.lock catkin_make -j2 --build build_fuzz \
  -DCATKIN_DEVEL_PREFIX="$ws/devel_fuzz" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPYTHON_EXECUTABLE=/usr/bin/python3 \
  -DCATKIN_ENABLE_TESTING=OFF -DMARVIS_FUZZ=ON -DMARVIS_SHARED_DATA="$data" \
  "-DCMAKE_C_FLAGS=$sanitize" "-DCMAKE_CXX_FLAGS=$sanitize" \
  marvis_render_fuzz_targets marvis_lighting_fuzz_targets marvis_tracking_fuzz_targets marvis_sim_fuzz_targets \
  > "$out/build.log" 2>&1 || { tail -30 "$out/build.log" >&2; echo "fuzz: the build failed (log: $out/build.log)" >&2; exit 1; }
cd "$top"

bin=$ws/devel_fuzz/lib/fuzz
targets=("$@")
if ((${#targets[@]} == 0)); then
  for f in "$bin"/fuzz_*; do [[ -x $f && $f != *.inputs ]] && targets+=("$(basename "$f")"); done
fi

# One target: its corpus seeded once from its inputs (files up to 4 MB; libFuzzer reads the
# first max_len bytes of each), then fuzzed for $seconds.
run_target() {
  local name=$1 corpus=$out/corpus/$1 crashes=$out/crashes/$1 tmp=/dev/shm/marvis_fuzz_$1
  mkdir -p "$corpus" "$crashes" "$tmp"
  while read -r input; do
    [[ -z $input || ! -e $input ]] && continue
    find "$input" -type f -size -4M -exec cp -n {} "$corpus/" \; 2>/dev/null || true
  done < "$bin/$name.inputs"
  TMPDIR=$tmp ASAN_OPTIONS=detect_leaks=1 ASAN_SYMBOLIZER_PATH=/usr/bin/llvm-symbolizer-16 \
    LSAN_OPTIONS=suppressions=$top/tools/lsan-suppressions.txt UBSAN_OPTIONS=print_stacktrace=1 \
    "$bin/$name" -max_total_time="$seconds" -timeout=10 -rss_limit_mb="$rss_mb" -max_len="$max_len" \
    -malloc_limit_mb="$rss_mb" -artifact_prefix="$crashes/" -print_final_stats=1 -close_fd_mask=1 \
    "$corpus" > "$out/$name.log" 2>&1 || true
  rm -rf "$tmp"
  local execs
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$out/$name.log" | tail -1 | grep -o '[0-9]*$' || echo 0)
  echo "fuzz: $name: ${execs:-0} executions in ${seconds} s, $(find "$crashes" -type f | wc -l) crash inputs"
}

echo "fuzz: ${#targets[@]} targets, ${seconds} s each, $jobs at a time (logs: build/fuzz/<target>.log)"
running=0
for t in "${targets[@]}"; do
  run_target "$t" &
  running=$((running + 1))
  if ((running >= jobs)); then wait -n || true; running=$((running - 1)); fi
done
wait

/usr/bin/python3 "$top/tools/fuzz_report.py" --out "$top/build/bench/reliability.json" --logs "$out" \
  --seconds "$seconds" "${targets[@]}"
