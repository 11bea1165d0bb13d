# MARVIS: two commands on a fresh machine.
#   make demo   set up what is missing, replay a generated recording through every node,
#               write the outputs under build/demo/ and say where they are
#   make test   set up what is missing, run every unit test and rostest; fails on any failure
#   make bench  every benchmark (build/bench/<name>.json); make bench-<name> for one
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
ROOT := $(CURDIR)
# The shared data: ../shared/data beside this checkout, or beside the one it was cloned from
# (tools/data_dir.sh; MARVIS_DATA overrides).
DATA ?= $(shell $(ROOT)/tools/data_dir.sh)
ROS := source $(ROOT)/tools/ros_env.sh;
BIN := $(ROOT)/catkin_ws/devel/lib
# REALISM=clean: the recordings before issue 14 (the head alone, no lens, independent noise);
# the default, real, adds the body and chair, fixed-pattern noise, lens distortion, a
# colour/depth offset and auto-exposure (generate_recording --help).
REALISM ?= real
GEN = $(ROS) $(BIN)/marvis_sim/generate_recording --data $(DATA) --realism $(REALISM) --if-changed

# Recordings: short ones for the tests (seconds), full-length ones for the demo and the
# benchmarks. Each is made once and remade only when its inputs (generator binary,
# volume, probe, photo, script, seed) change: see generate_recording --if-changed.
TEST_BAGS := bags/test/headsq_scan_3s.bag bags/test/chris_t1_scan_2s.bag bags/test/headsq_scan_live_8s.bag \
  bags/test/headsq_scan_occlusion_15s.bag bags/test/headsq_probe_bracket_3s.bag
DEMO_BAG := bags/demo/headsq_scan_live.bag
DEMO_OCCLUSION_BAG := bags/demo/headsq_scan_occlusion.bag
HEADS := headsq chris_t1
SCRIPTS := scan live fast occlusion leave
FULL_BAGS := $(foreach h,$(HEADS),$(foreach s,$(SCRIPTS),bags/$(h)_$(s).bag))

# The depth sensor's fixed error per pixel (issue 14): every recording of seed 1 is one
# simulated Kinect, calibrated once from its recording of a flat wall, as a user calibrates
# theirs (README: Calibrating the depth sensor). Remade when the wall recording is.
WALL_BAG := bags/calibration/wall_seed1.bag
DEPTH_PATTERN := bags/calibration/kinect_seed1.depthpattern

FUZZ_SECONDS ?= 600
.PHONY: depth-pattern all deps build test test-sanitize fuzz bench-reliability bench-reliability-replays bench-two-hosts soak check-install check-packaging format demo bench bench-ar bench-compositing bench-recordings recordings-env bench-tracking-start bench-tracking bench-tracking-peers bench-lighting bench-render bench-head-pose recordings recordings-test clean distclean

all: build

deps:
	@tools/install_deps.sh
	@tools/data_dir.sh > /dev/null  # the shared data is there, or a clear error

build: deps
	@tools/catkin.sh | tools/quiet_build.sh
	@# A first configure of a fresh clone caches an environment without the devel space's
	@# Python path (it did not exist yet), so rostests could not import our messages.
	@if grep -q "export PYTHONPATH=''" catkin_ws/build/catkin_generated/setup_cached.sh 2>/dev/null; then \
	  tools/catkin.sh --force-cmake | tools/quiet_build.sh; fi

recordings-test: build
	@mkdir -p bags/test
	@$(GEN) --out bags/test/headsq_scan_3s.bag --head headsq --script scan --duration 3 --seed 7
	@$(GEN) --out bags/test/chris_t1_scan_2s.bag --head chris_t1 --script scan --duration 2 --seed 7
	@$(GEN) --out bags/test/headsq_scan_live_8s.bag --head headsq --script scan_live --scan-seconds 5 --duration 8 --seed 7
	@$(GEN) --out bags/test/headsq_scan_occlusion_15s.bag --head headsq --script scan_occlusion --scan-seconds 5 --duration 15 --seed 7
	@$(GEN) --out bags/test/headsq_probe_bracket_3s.bag --head headsq --script still --duration 3 --seed 7 \
	  --probe $(DATA)/probes/grace.hdr --probe-bracket 3

depth-pattern: build
	@mkdir -p bags/calibration
	@$(GEN) --out $(WALL_BAG) --script wall --seed 1
	@if [ ! -f $(DEPTH_PATTERN) ] || [ $(WALL_BAG) -nt $(DEPTH_PATTERN) ]; then \
	  $(ROS) $(BIN)/marvis_tracking/calibrate_depth_pattern --bag $(WALL_BAG) --out $(DEPTH_PATTERN); fi

recordings: build
	@for h in $(HEADS); do for s in $(SCRIPTS); do \
	  $(GEN) --out bags/$${h}_$${s}.bag --head $$h --script $$s --seed 1; done; done

# Packaging checks (issue 15), counted with the tests: the package.xml files against
# tools/debian-packages.txt, catkin_lint, catkin-tools' isolated build and the install space.
PACKAGING_CHECKS := deps lint catkin-build install

test: build recordings-test
	@rm -rf catkin_ws/build/test_results
	@tools/catkin.sh tests 2>&1 | tools/quiet_build.sh
	@tools/catkin.sh run_tests -j1 2>&1 | tools/quiet_build.sh --tests
	@/usr/bin/python3 tools/check_packaging.py --junit-dir catkin_ws/build/test_results/marvis_packaging $(PACKAGING_CHECKS) \
	  || ls catkin_ws/build/test_results/marvis_packaging/packaging-*.xml >/dev/null 2>&1 \
	  || { echo 'make test: the packaging checks could not run' >&2; exit 1; }
	@tools/test_summary.sh

# An install space (catkin build), a downstream package built against it alone, and
# demo.launch run from it (tools/check_install.sh).
check-install: build recordings-test
	@/usr/bin/python3 tools/check_packaging.py install

# catkin_lint and the package.xml files against tools/debian-packages.txt (seconds).
check-packaging: deps
	@/usr/bin/python3 tools/check_packaging.py deps lint

demo: build depth-pattern
	@mkdir -p bags/demo
	@$(GEN) --out $(DEMO_BAG) --head headsq --script scan_live --scan-seconds 7.5 --duration 16 --seed 1
	@rm -rf build/demo; mkdir -p build/demo
	@$(ROS) roslaunch --skip-log-check marvis_bringup demo.launch bag:=$(ROOT)/$(DEMO_BAG) out:=$(ROOT)/build/demo depth_pattern:=$(ROOT)/$(DEPTH_PATTERN) volume:=$(DATA)/volumes/headsq_64x64x93_u16le.mhd clip:="$(VB_CLIP)" 2>&1 | tools/quiet_build.sh --launch
	@# The same chain on a scan and then a hand passing in front of the face: build/demo/occlusion.
	@$(GEN) --out $(DEMO_OCCLUSION_BAG) --head headsq --script scan_occlusion --scan-seconds 7.5 --duration 17.5 --seed 1
	@mkdir -p build/demo/occlusion
	@$(ROS) roslaunch --skip-log-check marvis_bringup demo.launch bag:=$(ROOT)/$(DEMO_OCCLUSION_BAG) out:=$(ROOT)/build/demo/occlusion depth_pattern:=$(ROOT)/$(DEPTH_PATTERN) volume:=$(DATA)/volumes/headsq_64x64x93_u16le.mhd clip:="$(VB_CLIP)" 2>&1 | tools/quiet_build.sh --launch
	@$(ROS) src/marvis_render/scripts/render_gallery.sh $(BIN)/marvis_render/marvis_render_volume $(DATA) build/demo/render
	@echo "demo outputs in $(ROOT)/build/demo:"; ls -1 build/demo | sed 's/^/  /'

bench: bench-recordings bench-lighting bench-render bench-head-pose bench-tracking bench-ar bench-compositing

# Every lighting environment (issue 14): `scan` of both heads under each shared HDR; wells is
# the benchmarks' own bags/<head>_scan.bag, the others bags/env/<head>_scan_<env>.bag.
ENVS := grace uffizi pisa ennis wells
ENV_BAG = $(if $(filter wells,$(2)),bags/$(1)_scan.bag,bags/env/$(1)_scan_$(2).bag)
ENV_BAGS := $(foreach h,$(HEADS),$(foreach e,$(ENVS),$(call ENV_BAG,$(h),$(e))))

recordings-env: build
	@mkdir -p bags/env
	@for h in $(HEADS); do for e in $(ENVS); do \
	  if [ $$e = wells ]; then out=bags/$${h}_scan.bag; probe=; \
	  else out=bags/env/$${h}_scan_$${e}.bag; probe="--probe $(DATA)/probes/$$e.hdr"; fi; \
	  $(GEN) --out $$out --head $$h --script scan --seed 1 $$probe; done; done

bench-recordings: build recordings-env
	@mkdir -p build/bench
	@$(ROS) $(BIN)/marvis_sim/bench_recordings --out build/bench/recordings.json $(ENV_BAGS)
	@../shared/tools/goals . 2>/dev/null || true

# Does reconstruction start under every environment, with and without a face (issue 14)?
# build/bench/tracking_start.json; its summary belongs in tracking.json.
bench-tracking-start: build recordings-env
	@mkdir -p build/bench
	@$(ROS) $(BIN)/marvis_sim/bench_tracking_start --out build/bench/tracking_start.json $(ENV_BAGS)

bench-tracking-peers: build depth-pattern
	@for h in $(HEADS); do for s in scan live; do $(GEN) --out bags/$${h}_$${s}.bag --head $$h --script $$s --seed 1; done; done
	@mkdir -p build/bench
	@$(ROS) $(BIN)/marvis_sim/bench_tracking_peers --data $(DATA) --depth-pattern $(DEPTH_PATTERN) --out build/bench/tracking_peers.json bags/headsq_scan.bag bags/chris_t1_scan.bag bags/headsq_live.bag bags/chris_t1_live.bag
	@../shared/tools/goals . 2>/dev/null || true

# Ours on every script of both heads (reconstruct on scan, then each script from the saved
# model), after the peers on the same frames and the start under every environment:
# tracking.json merges their summaries.
bench-tracking: bench-tracking-peers bench-tracking-start recordings depth-pattern
	@$(ROS) $(BIN)/marvis_sim/bench_tracking --data $(DATA) --bags bags --out build/bench/tracking.json \
	  --depth-pattern $(DEPTH_PATTERN) \
	  --peers build/bench/tracking_peers.json --start build/bench/tracking_start.json
	@../shared/tools/goals . 2>/dev/null || true

bench-lighting: build recordings-env
	@mkdir -p build/bench
	@$(ROS) $(BIN)/marvis_lighting/bench_lighting --data $(DATA) --out build/bench/lighting.json
	@$(ROS) $(BIN)/marvis_sim/bench_face_lighting --out build/bench/lighting_face.json --merge build/bench/lighting.json $(ENV_BAGS)
	@../shared/tools/goals . 2>/dev/null || true

bench-render: build
	@mkdir -p build/bench
	@$(ROS) xvfb-run -a $(BIN)/marvis_render/bench_render --data $(DATA) --out build/bench/render.json
	@../shared/tools/goals . 2>/dev/null || true

# Live AR end to end: per head, the scan then the live recording at 30 Hz of wall time through
# the whole chain in one nodelet manager (launch/bench_ar.launch); ar.json has the worst head.
AR_headsq := volume:=$(DATA)/volumes/headsq_64x64x93_u16le.mhd value_offset:=-1000 superior:=-z
AR_chris_t1 := volume:=$(DATA)/volumes/chris_t1.nii.gz
# One head through bench_ar.launch; its log in build/logs/bench_ar_HEAD.log.
define bench_ar_head
	@rm -rf build/bench/ar_$(1); mkdir -p build/bench/ar_$(1) build/logs
	@echo "bench-ar: $(1): the scan, then live, at 30 Hz through the chain (log: build/logs/bench_ar_$(1).log)"
	@$(ROS) roslaunch --skip-log-check marvis_bringup bench_ar.launch head:=$(1) data:=$(DATA) \
	  bags:="$(ROOT)/bags/$(1)_scan.bag $(ROOT)/bags/$(1)_live.bag" out:=$(ROOT)/build/bench/ar_$(1).json \
	  work:=$(ROOT)/build/bench/ar_$(1) depth_pattern:=$(ROOT)/$(DEPTH_PATTERN) $(AR_$(1)) > build/logs/bench_ar_$(1).log 2>&1 || true
	@grep -h "ar_bench: wrote" build/logs/bench_ar_$(1).log | sed 's/.*ar_bench: /  /' || echo "  bench-ar: $(1) wrote nothing (see the log)"

endef
bench-ar: build depth-pattern
	@for h in $(HEADS); do for s in scan live; do $(GEN) --out bags/$${h}_$${s}.bag --head $$h --script $$s --seed 1; done; done
	@mkdir -p build/bench
	$(foreach h,$(HEADS),$(call bench_ar_head,$(h)))
	@/usr/bin/python3 src/marvis_sim/scripts/merge_ar_bench.py build/bench/ar.json $(foreach h,$(HEADS),build/bench/ar_$(h).json)
	@../shared/tools/goals . 2>/dev/null || true

# Focus + context compositing (issue 13): headsq's scan then live through the chain once per
# technique (output rate, latency, the compositor's ms); VB-MRI on the same frames with one
# lateral half of the volume (index x < 0.5) clipped away (VB_CLIP), once with Algorithm 4's
# adaptive step and once with its fine step everywhere (its cost is the model's, not the
# modality's); then each head's scan then occlusion scored against the true occluder masks;
# build/bench/compositing.json.
TECHNIQUES := blend cam smooth_contours visible_background_ct
VB_CLIP := 0.5 0 0 1 1 1
define bench_compositing_run
	@mkdir -p build/bench/compositing_$(2) build/logs
	@echo "bench-compositing: $(2): $(1) through the chain (log: build/logs/bench_compositing_$(2).log)"
	@$(ROS) roslaunch --skip-log-check marvis_bringup bench_ar.launch head:=$(1) data:=$(DATA) registration_study:=false \
	  bags:="$(ROOT)/bags/$(1)_scan.bag $(ROOT)/bags/$(1)_$(3).bag" phases:="scan $(3)" technique:=$(4) \
	  score_occlusion:=$(if $(filter occlusion,$(3)),true,false) out:=$(ROOT)/build/bench/compositing_$(2).json \
	  work:=$(ROOT)/build/bench/compositing_$(2) depth_pattern:=$(ROOT)/$(DEPTH_PATTERN) $(AR_$(1)) $(5) > build/logs/bench_compositing_$(2).log 2>&1 || true

endef
bench-compositing: build depth-pattern
	@for h in $(HEADS); do for s in scan live occlusion; do $(GEN) --out bags/$${h}_$${s}.bag --head $$h --script $$s --seed 1; done; done
	@mkdir -p build/bench
	$(foreach t,$(TECHNIQUES),$(call bench_compositing_run,headsq,$(t),live,$(t)))
	$(call bench_compositing_run,headsq,visible_background_mri,live,visible_background_mri,clip:="$(VB_CLIP)")
	$(call bench_compositing_run,headsq,visible_background_mri_uniform,live,visible_background_mri,clip:="$(VB_CLIP)" clipped_cast_adaptive:=false)
	$(foreach h,$(HEADS),$(call bench_compositing_run,$(h),occlusion_$(h),occlusion,blend))
	@/usr/bin/python3 src/marvis_sim/scripts/merge_compositing_bench.py build/bench/compositing.json \
	  $(foreach t,$(TECHNIQUES) visible_background_mri visible_background_mri_uniform,$(t)=build/bench/compositing_$(t).json) \
	  $(foreach h,$(HEADS),occlusion=build/bench/compositing_occlusion_$(h).json)
	@../shared/tools/goals . 2>/dev/null || true

# The whole test suite on a workspace built with sanitizers (issue 16, item 2; tools/sanitize.sh):
# SANITIZER=asan (AddressSanitizer + UndefinedBehaviorSanitizer + LeakSanitizer) or tsan, in
# build/sanitize/<kind>/; sanitizer_errors into build/bench/reliability.json. Not part of make test.
SANITIZER ?= asan
test-sanitize: build recordings-test
	@tools/sanitize.sh $(SANITIZER)

# Fuzzing (issue 16): every input a user or a device hands us, with clang, libFuzzer, ASan and
# UBSan, FUZZ_SECONDS each (tools/fuzz.sh; figures in build/bench/reliability.json). make test
# replays each target's corpus (seeds and every crash once found) as a regression test.
fuzz: deps
	@FUZZ_SECONDS=$(FUZZ_SECONDS) tools/fuzz.sh $(FUZZ_TARGETS)
	@../shared/tools/goals . 2>/dev/null || true

# Reliability figures (issue 16): the privacy and fault replays, the hour's soak, two hosts and the
# suite under ASan + UBSan (sanitizer_errors; its tests' failures are listed, not fatal here).
bench-reliability: build recordings-test bench-reliability-replays soak bench-two-hosts
	@tools/sanitize.sh asan || true

# The privacy replay and the faults' replay (each a few minutes).
bench-reliability-replays: build recordings-test
	@mkdir -p build/bench
	@$(ROS) rostest marvis_sim privacy_chain.test root:=$(ROOT) \
	  series:=$(ROOT)/catkin_ws/devel/share/marvis_sim/test_data/identified_series \
	  report:=$(ROOT)/build/bench/reliability.json > build/logs/bench_reliability.log 2>&1 || true
	@grep -h "check_privacy:" build/logs/bench_reliability.log | sed 's/.*check_privacy: /  privacy: /' | head -1 || true
	@$(ROS) rostest marvis_sim faults_chain.test root:=$(ROOT) \
	  report:=$(ROOT)/build/bench/reliability.json > build/logs/bench_faults.log 2>&1 || true
	@python3 -c "import json; s=json.load(open('build/bench/reliability.json'))['summary']; \
	  print('  faults: %s of %s survived' % (s.get('faults_survived'), s.get('faults_tried')))" || true
	@../shared/tools/goals . 2>/dev/null || true

# Load (issue 16, item 4): the recorded session looped through the whole graph at 30 Hz for
# SOAK_MINUTES (60); memory, rate, latency and the log; build/bench/reliability.json.
SOAK_MINUTES ?= 60
soak: build recordings-test
	@mkdir -p build/bench build/logs
	@echo "soak: $(SOAK_MINUTES) min through the chain (log: build/logs/soak.log)"
	@$(ROS) rostest marvis_sim soak_chain.test root:=$(ROOT) minutes:=$(SOAK_MINUTES) \
	  report:=$(ROOT)/build/bench/reliability.json > build/logs/soak.log 2>&1 || true
	@python3 -c "import json; s=json.load(open('build/bench/reliability.json'))['soak']; \
	  print('  soak: %(minutes)s min, RSS growth %(rss_growth_mb)s MB, %(fps_min)s augmented images/s at least, %(errors_logged)s errors' % s)" || true
	@../shared/tools/goals . 2>/dev/null || true

# Two hosts (issue 16, item 5): the chain split over two network namespaces, 5 ms each way and
# 1 % loss between them, against the same bench on one host; build/bench/reliability.json.
bench-two-hosts: build
	@for s in scan live; do $(GEN) --out bags/headsq_$${s}.bag --head headsq --script $$s --seed 1; done
	@mkdir -p build/bench
	@tools/two_hosts.sh $(ROOT)/build/bench/reliability.json
	@../shared/tools/goals . 2>/dev/null || true

bench-head-pose: build
	@mkdir -p build/bench
	@$(ROS) $(BIN)/marvis_sim/bench_head_pose --data $(DATA) --out build/bench/head_pose.json
	@../shared/tools/goals . 2>/dev/null || true

# The C++ style (.clang-format: Google's, 120 columns) applied to every source file. A developer's
# tool, not part of the set-up: apt-get install clang-format.
format:
	@command -v clang-format >/dev/null || { echo "make format: clang-format is not installed (apt-get install clang-format)"; exit 1; }
	@git ls-files 'src/*.cpp' 'src/*.hpp' 'src/*.h' 'src/*.tpp' 'tests/*.cpp' 'tests/*.hpp' | xargs clang-format -i

clean:
	rm -rf catkin_ws/build catkin_ws/devel catkin_ws/build_fuzz catkin_ws/devel_fuzz build

distclean: clean
	rm -rf bags/*.bag bags/*.key bags/*.yaml bags/*.png bags/*.tum bags/*_occluder bags/test bags/demo bags/env bags/real
