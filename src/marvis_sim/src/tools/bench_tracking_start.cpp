// bench_tracking_start (issue 14): does reconstruction start under every lighting
// environment? For each `scan` recording, FaceSegmenter and KinfuTracker run as in
// bench_tracking (segmentation restricted to the head while reconstructing, then the
// tracker) until the model has started and integrated `--frames-after` more frames. Reported
// per recording: the frame the model started at, what seeded the head there (face detector,
// depth blob), the first frame with a face, the frames tracked after the start and how far
// the started model's origin lies from the true head centre. Each recording runs twice: with
// the library's defaults, and as before issue 14 (the seed's Haar cascade alone, no depth
// blob), and with the depth blob alone (no face searched), for the record.
//
// Usage: bench_tracking_start --out build/bench/tracking_start.json [--frames-after N] SCAN_BAG...
// The head and environment of each recording are read from its NAME.yaml.
#include "marvis_sim/bag_frames.hpp"
#include "marvis_tracking/face_segmentation.hpp"
#include "marvis_tracking/kinfu_tracker.hpp"

#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

using namespace marvis_tracking;

namespace {

struct StartResult {
  bool started = false;
  int start_frame = -1;  // 0-based; -1 when it never started
  int first_face_frame = -1;
  HeadSource source = HeadSource::None;
  int frames_after = 0, tracked_after = 0;
  double origin_error_mm = -1;  // started model origin against the true head centre
  int frames_read = 0;
};

struct Recording {
  std::string bag, head, environment;
  StartResult now, before, blob_only;
};

StartResult runStart(const std::string& bag, const FaceSegmentationParams& seg_params, int frames_after,
                     bool detect_faces = true) {
  StartResult res;
  marvis_sim::BagFrameReader reader(bag);
  marvis_sim::RgbdFrame f;
  FaceSegmenter segmenter(seg_params);
  std::unique_ptr<KinfuTracker> tracker;
  for (int i = 0; reader.next(f); ++i) {
    if (!tracker) {
      tracker = std::make_unique<KinfuTracker>(KinfuParams{}, marvis_sim::intrinsicsOf(f));
      segmenter.setFocalLength(float(f.fx));
    }
    res.frames_read = i + 1;
    const bool reconstructing = !tracker->frozen();
    const SegmentedDepth seg = segmenter.process(f.rgb, f.depth_mm, reconstructing, false, detect_faces);
    if (seg.face_detected && res.first_face_frame < 0) res.first_face_frame = i;
    const FrameReport r = tracker->process(seg.depth_m, seg.raw_m);
    if (!res.started && tracker->hasModel()) {
      res.started = true;
      res.start_frame = i;
      res.source = seg.head_source;
      // The model's origin is put head_centre_depth behind the first view's centroid: near
      // the head's centre when the head, and only the head, seeded it.
      if (f.has_ground_truth)
        res.origin_error_mm =
            (tracker->pose().translation().cast<double>() - f.camera_from_head_gt.translation()).norm() * 1000;
      continue;
    }
    if (res.started) {
      ++res.frames_after;
      res.tracked_after += r.tracked;
      if (res.frames_after >= frames_after) break;
    }
  }
  return res;
}

void printResult(const Recording& r, const char* config, const StartResult& s) {
  std::printf("%-9s %-7s %-7s %-8s start %4d (%-13s) first face %4d, tracked %d/%d after, origin %.0f mm off\n",
              r.head.c_str(), r.environment.c_str(), config, s.started ? "started" : "NO START", s.start_frame,
              toString(s.source), s.first_face_frame, s.tracked_after, s.frames_after, s.origin_error_mm);
  std::fflush(stdout);
}

void writeResult(std::ofstream& json, const StartResult& s) {
  json << "{\"started\": " << (s.started ? "true" : "false") << ", \"start_frame\": " << s.start_frame
       << ", \"seeded_by\": \"" << toString(s.source) << "\", \"first_face_frame\": " << s.first_face_frame
       << ", \"frames_after_start\": " << s.frames_after << ", \"tracked_after_start\": " << s.tracked_after
       << ", \"origin_error_mm\": " << s.origin_error_mm << ", \"frames_read\": " << s.frames_read << "}";
}

}  // namespace

int main(int argc, char** argv) {
  std::string out = "build/bench/tracking_start.json";
  int frames_after = 30;
  std::vector<std::string> bags;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc)
      out = argv[++i];
    else if (a == "--frames-after" && i + 1 < argc)
      frames_after = std::stoi(argv[++i]);
    else if (!a.empty() && a[0] == '-') {
      std::cerr << "bench_tracking_start: unknown option " << a << "\n";
      return 2;
    } else
      bags.push_back(a);
  }
  if (bags.empty()) {
    std::cerr << "usage: bench_tracking_start [--out JSON] [--frames-after N] SCAN_BAG...\n";
    return 2;
  }
  try {
    FaceSegmentationParams seed;  // before issue 14: the seed's cascade alone, no depth blob
    seed.detector.fallbacks.clear();
    seed.blob_after_frames = -1;
    std::vector<Recording> recs;
    int started = 0, by_face = 0, started_before = 0, started_blob = 0;
    for (const std::string& bag : bags) {
      Recording r;
      r.bag = bag;
      r.head = marvis_sim::sidecarValue(bag, "head");
      r.environment = marvis_sim::sidecarEnvironment(bag);
      if (r.head.empty() || r.environment.empty())
        throw std::runtime_error("no head or environment in the yaml of " + bag);
      r.now = runStart(bag, FaceSegmentationParams{}, frames_after);
      printResult(r, "default", r.now);
      r.before = runStart(bag, seed, frames_after);
      printResult(r, "before", r.before);
      r.blob_only = runStart(bag, FaceSegmentationParams{}, frames_after, false);
      printResult(r, "blob", r.blob_only);
      started += r.now.started;
      by_face += r.now.started && r.now.source == HeadSource::FaceDetector;
      started_before += r.before.started;
      started_blob += r.blob_only.started;
      recs.push_back(r);
    }
    const double n = double(recs.size());
    std::printf("\nstarted %d/%zu (%d seeded by the face detector); before issue 14: %d; depth blob alone: %d\n",
                started, recs.size(), by_face, started_before, started_blob);
    std::ofstream json(out);
    if (!json) throw std::runtime_error("cannot write " + out);
    json << "{\n  \"summary\": {\n    \"start_success_ratio_env\": " << started / n
         << ",\n    \"face_detect_started_ratio_env\": " << by_face / n
         << ",\n    \"start_success_ratio_env_before\": " << started_before / n
         << ",\n    \"start_success_ratio_env_depth_blob_alone\": " << started_blob / n
         << "\n  },\n  \"recordings\": [";
    for (std::size_t i = 0; i < recs.size(); ++i) {
      json << (i ? ",\n" : "\n") << "    {\"bag\": \"" << recs[i].bag << "\", \"head\": \"" << recs[i].head
           << "\", \"environment\": \"" << recs[i].environment << "\",\n     \"default\": ";
      writeResult(json, recs[i].now);
      json << ",\n     \"before\": ";
      writeResult(json, recs[i].before);
      json << ",\n     \"depth_blob_alone\": ";
      writeResult(json, recs[i].blob_only);
      json << "}";
    }
    json << "\n  ]\n}\n";
    std::printf("wrote %s\n", out.c_str());
  } catch (const std::exception& e) {
    std::cerr << "bench_tracking_start: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
