// bench_recordings: figures of the generated recordings against the foundation issue's goals.
//  - face_detect_rate_frontal: share of `scan` frames facing the camera within 20 deg in
//    which the library's face detector (full-resolution search) finds a face that lies on the
//    head (worst head, the wells environment);
//  - face_detect_rate_frontal_min_env (issue 14): the same with the detector exactly as the
//    tracking library runs it (half resolution, in FaceSegmenter: whole-image searches over
//    the depth in front of the cut), for each lighting environment and head; the worst of
//    them. Alternatives (single cascades, the seed's detector) are measured beside it;
//  - depth_noise_sigma_mm_at_0_7m: measured standard deviation of the simulated sensor on a
//    fronto-parallel plane at 0.7 m, against model_noise_sigma_mm_at_0_7m (Nguyen 2012).
// The environment and head of each recording are read from its NAME.yaml.
// Usage: bench_recordings --out build/bench/recordings.json BAG...
#include "marvis_sim/bag_frames.hpp"
#include "marvis_sim/kinect_noise.hpp"
#include "marvis_sim/motion.hpp"
#include "marvis_sim/scene.hpp"
#include "marvis_tracking/face_detector.hpp"
#include "marvis_tracking/face_segmentation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <vector>

using namespace marvis_sim;

namespace {

// One detector configuration measured on one recording: the detector alone on the whole
// image, or inside FaceSegmenter as the tracker runs it (whole-image searches limited to the
// depth in front of the cut, faces without depth dropped).
struct Candidate {
  std::string name;
  marvis_tracking::FaceDetectorParams params;
  bool in_segmenter = false;
};

struct CandidateFigures {
  int found = 0, off_head = 0;  // frames with a face on the head / a detection elsewhere only
  double ms_sum = 0;            // whole-image search time
};

struct FaceFigures {
  std::string bag, head, environment;
  int frontal = 0;
  std::vector<CandidateFigures> candidates;  // in the order of candidates()
  std::vector<double> live_ms;               // detection as the segmenter runs it, every frame
  std::vector<double> live_ms_seed;          // ... with the seed's detector, in the same run
  double rate(std::size_t c) const { return frontal ? double(candidates[c].found) / frontal : 0.0; }
};

const std::string kHaar = "/usr/share/opencv4/haarcascades/";
const std::string kLbp = "/usr/share/opencv4/lbpcascades/";

// The library's default first (full resolution; the tracker's half resolution, alone and in
// the segmenter), then the seed's detector and the alternatives that were tried, each alone.
std::vector<Candidate> candidates() {
  using marvis_tracking::Contrast;
  using marvis_tracking::FaceDetectorParams;
  auto single = [](const std::string& path, Contrast contrast, int min_neighbors = 4) {
    FaceDetectorParams p;
    p.cascade_path = path;
    p.contrast = contrast;
    p.min_neighbors = min_neighbors;
    p.fallbacks.clear();
    return p;
  };
  FaceDetectorParams full;
  full.downscale = 1.0;
  const std::string haar = kHaar + "haarcascade_frontalface_default.xml";
  return {
      {"default_full_resolution", full},
      {"default", FaceDetectorParams{}},
      {"default_in_segmenter", FaceDetectorParams{}, true},
      {"haar_equalized (seed, before issue 14)", single(haar, Contrast::EqualizeHist)},
      {"haar_equalized_in_segmenter", single(haar, Contrast::EqualizeHist), true},
      {"haar_plain", single(haar, Contrast::None)},
      {"haar_plain_min_neighbors_2", single(haar, Contrast::None, 2)},
      {"haar_alt2_local_normalized", single(kHaar + "haarcascade_frontalface_alt2.xml", Contrast::LocalNormalize)},
      {"lbp_local_normalized", single(kLbp + "lbpcascade_frontalface.xml", Contrast::LocalNormalize)},
  };
}
constexpr std::size_t kDefaultFull = 0, kDefault = 1, kDefaultInSegmenter = 2, kSeed = 3;

// A detection counts when it lies on the head: the registered depth at the box centre
// (median of its middle ninth) is within 20 cm in front of / 5 cm behind the head centre.
bool onTheHead(const cv::Rect& box, const cv::Mat& depth_mm, const Eigen::Isometry3d& camera_from_head) {
  const cv::Rect mid(box.x + box.width / 3, box.y + box.height / 3, box.width / 3, box.height / 3);
  std::vector<uint16_t> d;
  for (int y = mid.y; y < mid.br().y; ++y)
    for (int x = mid.x; x < mid.br().x; ++x)
      if (const uint16_t v = depth_mm.at<uint16_t>(y, x)) d.push_back(v);
  if (d.size() < mid.area() / 4) return false;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  const double z = d[d.size() / 2] / 1000.0, head_z = camera_from_head.translation().z();
  return z > head_z - 0.2 && z < head_z + 0.05;
}

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

FaceFigures faceRate(const std::string& path, const std::vector<Candidate>& cands) {
  FaceFigures fig;
  fig.bag = path;
  fig.head = sidecarValue(path, "head");
  fig.environment = sidecarEnvironment(path);
  if (fig.head.empty() || fig.environment.empty())
    throw std::runtime_error("no head or environment in the yaml of " + path);
  fig.candidates.resize(cands.size());
  std::vector<std::unique_ptr<marvis_tracking::FaceSegmenter>> detectors;
  for (const Candidate& c : cands) {
    marvis_tracking::FaceSegmentationParams p;
    p.detector = c.params;
    detectors.push_back(std::make_unique<marvis_tracking::FaceSegmenter>(p));
  }
  marvis_tracking::FaceSegmenter live;  // the default detector as the tracker runs it, frame after frame
  marvis_tracking::FaceSegmentationParams seed_params;
  seed_params.detector = cands[kSeed].params;
  marvis_tracking::FaceSegmenter live_seed(seed_params);
  // The frames as the nodes see them: colour paired with its depth (a realistic recording
  // captures it 12 ms later), both rectified, the ground truth at the depth's stamp.
  marvis_sim::BagFrameReader reader(path);
  marvis_sim::RgbdFrame frame;
  while (reader.next(frame)) {
    if (!frame.has_ground_truth) continue;
    const cv::Mat& rgb = frame.rgb;
    const cv::Mat& depth = frame.depth_mm;
    const Eigen::Isometry3d head = frame.camera_from_head_gt;
    fig.live_ms.push_back(live.process(rgb, depth, true).detect_ms);
    fig.live_ms_seed.push_back(live_seed.process(rgb, depth, true).detect_ms);
    if (faceAngleToCamera(head) > 20.0) continue;
    ++fig.frontal;
    for (std::size_t c = 0; c < detectors.size(); ++c) {
      detectors[c]->reset();  // every frame searched whole: no help from the last face
      std::optional<cv::Rect> face;
      const auto t0 = std::chrono::steady_clock::now();
      if (cands[c].in_segmenter) {
        const marvis_tracking::SegmentedDepth seg = detectors[c]->process(rgb, depth, false);
        if (seg.face_detected) face = seg.face;  // depth pixels: the recordings register depth 1:1
      } else {
        face = detectors[c]->detector().detect(rgb);
      }
      fig.candidates[c].ms_sum += msSince(t0);
      if (face && onTheHead(*face, depth, head))
        ++fig.candidates[c].found;
      else if (face)
        ++fig.candidates[c].off_head;
    }
  }
  return fig;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, std::size_t(q * (v.size() - 1) + 0.5))];
}

double meanOf(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / v.size();
}

}  // namespace

int main(int argc, char** argv) {
  std::string out = "build/bench/recordings.json";
  std::vector<std::string> bags;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc)
      out = argv[++i];
    else
      bags.push_back(a);
  }
  if (bags.empty()) {
    std::cerr << "usage: bench_recordings [--out JSON] SCAN_BAG...\n";
    return 2;
  }
  try {
    const std::vector<Candidate> cands = candidates();
    std::vector<FaceFigures> faces;
    for (const std::string& b : bags) {
      faces.push_back(faceRate(b, cands));
      std::cout << "bench_recordings: " << b << ": " << faces.back().frontal << " frontal frames\n" << std::flush;
    }
    const double sigma = measureWallNoise(0.7, KinectNoiseParams{}, 20) * 1000.0, model = modelAxialSigma(0.7) * 1000.0;
    // The foundation figure on the benchmarks' own environment (wells), and the worst one over
    // every environment with the tracker's own detector.
    double worst_wells = 1.0, worst_env = 1.0, worst_env_seed = 1.0;
    bool any_wells = false;
    for (const FaceFigures& f : faces) {
      if (f.environment == "wells") worst_wells = std::min(worst_wells, f.rate(kDefaultFull)), any_wells = true;
      worst_env = std::min(worst_env, f.rate(kDefaultInSegmenter));
      worst_env_seed = std::min(worst_env_seed, f.rate(kSeed));
    }
    if (!any_wells) throw std::runtime_error("no recording lit by wells.hdr among the bags");
    std::vector<double> live_all, live_all_seed;
    for (const FaceFigures& f : faces) {
      live_all.insert(live_all.end(), f.live_ms.begin(), f.live_ms.end());
      live_all_seed.insert(live_all_seed.end(), f.live_ms_seed.begin(), f.live_ms_seed.end());
    }

    std::printf("\nfrontal face detection rate (whole-image search each frame), off-head detections in ()\n");
    std::printf("%-44s", "detector");
    for (const FaceFigures& f : faces)
      std::printf(" %14s", (f.head.substr(0, 6) + "/" + f.environment.substr(0, 6)).c_str());
    std::printf(" %8s\n", "ms/det");
    for (std::size_t c = 0; c < cands.size(); ++c) {
      std::printf("%-44s", cands[c].name.c_str());
      double ms = 0;
      int n = 0;
      for (const FaceFigures& f : faces) {
        std::printf("   %5.3f (%3d)", f.rate(c), f.candidates[c].off_head);
        ms += f.candidates[c].ms_sum, n += f.frontal;
      }
      std::printf(" %8.1f\n", n ? ms / n : 0.0);
    }
    std::printf(
        "\ndetection in the live path (FaceSegmenter, every frame): %.2f ms mean, %.2f ms p95 per frame"
        " (the seed's detector in the same run: %.2f / %.2f ms)\n",
        meanOf(live_all), percentile(live_all, 0.95), meanOf(live_all_seed), percentile(live_all_seed, 0.95));
    std::printf("\n%-40s %10s %10s\n", "depth noise on a plane at 0.7 m", "measured", "model");
    std::printf("%-40s %10.3f %10.3f  (ratio %.3f)\n", "sigma (mm)", sigma, model, sigma / model);
    for (double z : {0.5, 1.0, 1.3, 2.0})
      std::printf("%-40s %10.3f %10.3f\n", ("sigma (mm) at " + std::to_string(z).substr(0, 3) + " m").c_str(),
                  measureWallNoise(z, KinectNoiseParams{}) * 1000.0, modelAxialSigma(z) * 1000.0);

    std::ofstream json(out);
    if (!json) throw std::runtime_error("cannot write " + out);
    json << "{\n  \"summary\": {\n    \"face_detect_rate_frontal\": " << worst_wells
         << ",\n    \"face_detect_rate_frontal_min_env\": " << worst_env
         << ",\n    \"face_detect_rate_frontal_min_env_seed_detector\": " << worst_env_seed
         << ",\n    \"face_detect_ms_per_frame_mean\": " << meanOf(live_all)
         << ",\n    \"face_detect_ms_per_frame_p95\": " << percentile(live_all, 0.95)
         << ",\n    \"face_detect_ms_per_frame_mean_seed_detector\": " << meanOf(live_all_seed)
         << ",\n    \"face_detect_ms_per_frame_p95_seed_detector\": " << percentile(live_all_seed, 0.95)
         << ",\n    \"depth_noise_sigma_mm_at_0_7m\": " << sigma << ",\n    \"model_noise_sigma_mm_at_0_7m\": " << model
         << "\n  },\n  \"face_detection\": [";
    for (std::size_t i = 0; i < faces.size(); ++i) {
      const FaceFigures& f = faces[i];
      json << (i ? ",\n" : "\n") << "    {\"bag\": \"" << f.bag << "\", \"head\": \"" << f.head
           << "\", \"environment\": \"" << f.environment << "\", \"frontal_frames\": " << f.frontal
           << ", \"found\": " << f.candidates[kDefaultFull].found << ", \"rate\": " << f.rate(kDefaultFull)
           << ", \"rate_half_resolution\": " << f.rate(kDefault)
           << ", \"rate_in_segmenter\": " << f.rate(kDefaultInSegmenter) << ", \"live_ms_mean\": " << meanOf(f.live_ms)
           << ", \"live_ms_p95\": " << percentile(f.live_ms, 0.95)
           << ", \"live_ms_mean_seed_detector\": " << meanOf(f.live_ms_seed) << ",\n     \"detectors\": {";
      for (std::size_t c = 0; c < cands.size(); ++c)
        json << (c ? ", " : "") << "\"" << cands[c].name << "\": {\"rate\": " << f.rate(c)
             << ", \"off_head\": " << f.candidates[c].off_head
             << ", \"ms\": " << (f.frontal ? f.candidates[c].ms_sum / f.frontal : 0.0) << "}";
      json << "}}";
    }
    json << "\n  ]\n}\n";
    std::printf("\nwrote %s\n", out.c_str());
  } catch (const std::exception& e) {
    std::cerr << "bench_recordings: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
