// bench_face_lighting (issue 17, item 2): lighting estimated from the patient's face, as the
// FaceLighting nodelet does, on the `scan` recordings of both heads under the five HDRs,
// against each recording's true environment. Per recording: FaceSegmenter and KinfuTracker
// run as in the chain (reconstruction finished after --finish-after integrated frames, then
// tracking); on every --every-th tracked frame after that, the model's depth at the tracked
// pose gives the normals and the rectified colour image the values (face_lighting.hpp, its
// defaults: skin-albedo prior; exposure: the recording's colour exposure, without the
// auto-exposure's drift, which a driver does not report). The truth, the environment's SH
// in the colour camera's frame, is re-projected here with a basis of this file's own from the
// sidecar's world-frame SH, sharing no code with the estimator.
//
// Usage: bench_face_lighting [--out build/bench/lighting_face.json] [--merge build/bench/lighting.json]
//                            [--finish-after N] [--every N] [--band2-ridge R] SCAN_BAG...
#include "marvis_lighting/face_lighting.hpp"
#include "marvis_lighting/light_probe.hpp"
#include "marvis_sim/bag_frames.hpp"
#include "marvis_sim/recording.hpp"
#include "marvis_tracking/face_segmentation.hpp"
#include "marvis_tracking/kinfu_tracker.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

using Sh9 = std::array<double, 9>;  // grey coefficients

// Real SH of bands 0-2, order (0,0) (1,-1) (1,0) (1,1) (2,-2) (2,-1) (2,0) (2,1) (2,2), as
// marvis_msgs carries them (written out again here, not taken from the estimator's library).
Sh9 basis(const Eigen::Vector3d& d) {
  const double x = d.x(), y = d.y(), z = d.z(), pi = M_PI;
  return {0.5 / std::sqrt(pi),
          std::sqrt(3 / (4 * pi)) * y,
          std::sqrt(3 / (4 * pi)) * z,
          std::sqrt(3 / (4 * pi)) * x,
          std::sqrt(15 / (4 * pi)) * x * y,
          std::sqrt(15 / (4 * pi)) * y * z,
          std::sqrt(5 / (16 * pi)) * (3 * z * z - 1),
          std::sqrt(15 / (4 * pi)) * x * z,
          std::sqrt(15 / (16 * pi)) * (x * x - y * y)};
}

// The world-frame SH in the camera frame: sh_cam(d) = sh_world(R_world_camera d), projected
// by quadrature over 20000 directions (Fibonacci sphere; exact enough for band 2).
Sh9 inCameraFrame(const Sh9& world, const Eigen::Matrix3d& R_world_camera) {
  const int n = 20000;
  Sh9 out{};
  for (int k = 0; k < n; ++k) {
    const double z = 1 - 2 * (k + 0.5) / n, r = std::sqrt(1 - z * z), phi = k * M_PI * (3 - std::sqrt(5.0));
    const Eigen::Vector3d d(r * std::cos(phi), r * std::sin(phi), z);
    const Sh9 yw = basis(R_world_camera * d), yc = basis(d);
    double f = 0;
    for (int i = 0; i < 9; ++i) f += world[i] * yw[i];
    for (int i = 0; i < 9; ++i) out[i] += f * yc[i] * 4 * M_PI / n;
  }
  return out;
}

// The seed's ARA on grey coefficients (a true 0 scored against |L00|).
double ara(const Sh9& e, const Sh9& t) {
  double sum = 0;
  for (int i = 0; i < 9; ++i) sum += 1 - std::abs(e[i] - t[i]) / (t[i] != 0 ? std::abs(t[i]) : std::abs(t[0]));
  return sum / 9;
}

// Irradiance at a unit normal from grey radiance SH (Ramamoorthi & Hanrahan's cosine lobe per
// band: pi, 2 pi / 3, pi / 4), with this file's basis.
double irradianceOf(const Sh9& radiance, const Eigen::Vector3d& n) {
  const double lobe[9] = {M_PI,     2 * M_PI / 3, 2 * M_PI / 3, 2 * M_PI / 3, M_PI / 4,
                          M_PI / 4, M_PI / 4,     M_PI / 4,     M_PI / 4};
  const Sh9 y = basis(n);
  double e = 0;
  for (int i = 0; i < 9; ++i) e += lobe[i] * radiance[i] * y[i];
  return e;
}

Sh9 greyOf(const marvis_lighting::ShCoefficients& sh) {
  Sh9 grey;
  for (int k = 0; k < 9; ++k) grey[k] = 0.2126 * sh.rgb[k].x() + 0.7152 * sh.rgb[k].y() + 0.0722 * sh.rgb[k].z();
  return grey;
}

double angleDeg(const Sh9& a, const Sh9& b) {
  const Eigen::Vector3d u(a[3], a[1], a[2]), v(b[3], b[1], b[2]);
  return std::acos(std::clamp(u.normalized().dot(v.normalized()), -1.0, 1.0)) * 180 / M_PI;
}

// A JSON number, or null for a figure that could not be measured.
std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream s;
  s << v;
  return s.str();
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The sidecar's `sh_world_rgb: [[r, g, b], ...]` as grey coefficients.
Sh9 sidecarSh(const std::string& bag) {
  std::string text = marvis_sim::sidecarValue(bag, "sh_world_rgb");
  for (char& c : text)
    if (c == '[' || c == ']' || c == ',') c = ' ';
  std::istringstream in(text);
  Sh9 grey{};
  for (int i = 0; i < 9; ++i) {
    double r, g, b;
    if (!(in >> r >> g >> b)) throw std::runtime_error("no sh_world_rgb in the yaml of " + bag);
    grey[i] = 0.2126 * r + 0.7152 * g + 0.0722 * b;
  }
  return grey;
}

struct Result {
  std::string bag, head, environment;
  int estimates = 0;
  double ara_median = std::nan(""), dir_err_median = std::nan(""), ms_median = std::nan("");
  // The same pixels shaded with the true SH and the albedo prior: the fit's own error.
  double ceiling_ara_median = std::nan(""), ceiling_dir_err_median = std::nan("");
};

Result run(const std::string& bag, int finish_after, int every, double band2_ridge) {
  Result res;
  res.bag = bag;
  res.head = marvis_sim::sidecarValue(bag, "head");
  res.environment = marvis_sim::sidecarEnvironment(bag);
  const Sh9 world = sidecarSh(bag);
  const marvis_sim::Rig rig = marvis_sim::defaultRig();
  const Eigen::Matrix3d R_world_camera = (rig.world_from_camera_link * rig.camera_link_from_rgb_optical).linear();
  const Sh9 truth = inCameraFrame(world, R_world_camera);
  marvis_lighting::FaceLightingParams params;
  params.exposure = std::stod(marvis_sim::sidecarValue(bag, "exposure"));
  if (band2_ridge >= 0) params.band2_ridge = band2_ridge;

  marvis_sim::BagFrameReader reader(bag);
  marvis_sim::RgbdFrame f;
  marvis_tracking::FaceSegmenter segmenter{marvis_tracking::FaceSegmentationParams{}};
  std::unique_ptr<marvis_tracking::KinfuTracker> tracker;
  std::vector<double> aras, errors, ms, ceiling_aras, ceiling_errors;
  int tracked_since_finish = 0;
  for (int i = 0; reader.next(f); ++i) {
    if (!tracker) {
      tracker =
          std::make_unique<marvis_tracking::KinfuTracker>(marvis_tracking::KinfuParams{}, marvis_sim::intrinsicsOf(f));
      segmenter.setFocalLength(float(f.fx));
    }
    const bool reconstructing = !tracker->frozen();
    const marvis_tracking::SegmentedDepth seg = segmenter.process(f.rgb, f.depth_mm, reconstructing);
    const marvis_tracking::FrameReport r = tracker->process(seg.depth_m, seg.raw_m);
    if (reconstructing) {
      if (tracker->hasModel() && tracker->integratedFrames() >= finish_after) tracker->finishReconstruction();
      continue;
    }
    if (!r.tracked || (tracked_since_finish++ % every) != 0) continue;
    const auto t0 = std::chrono::steady_clock::now();
    const cv::Mat normals = marvis_lighting::normalsFromDepth(tracker->modelView().depth, f.fx, f.fy, f.cx, f.cy);
    std::string why;
    const auto samples = marvis_lighting::faceSamples(f.rgb, normals, cv::Mat(), f.fx, f.fy, f.cx, f.cy, params);
    const auto sh = marvis_lighting::estimateShFromFace(samples, params, why);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (!sh) continue;
    aras.push_back(ara(greyOf(*sh), truth));
    errors.push_back(angleDeg(greyOf(*sh), truth));
    // The ceiling: the same pixels, shaded here with the true SH at the model's normals and the
    // albedo prior (Lambertian, clamped at 0), estimated again. What it misses is the fit's own.
    auto shaded = samples;
    for (auto& smp : shaded)
      smp.rgb = (params.exposure * params.albedo * std::max(0.0, irradianceOf(truth, smp.normal.cast<double>())) / M_PI)
                    .cast<float>();
    if (const auto ceiling = marvis_lighting::estimateShFromFace(shaded, params, why)) {
      ceiling_aras.push_back(ara(greyOf(*ceiling), truth));
      ceiling_errors.push_back(angleDeg(greyOf(*ceiling), truth));
    }
  }
  res.estimates = int(aras.size());
  res.ceiling_ara_median = median(ceiling_aras);
  res.ceiling_dir_err_median = median(ceiling_errors);
  res.ara_median = median(aras);
  res.dir_err_median = median(errors);
  res.ms_median = median(ms);
  return res;
}

// Puts the summary keys into an existing JSON object's "summary" (bench-lighting's file).
void mergeSummary(const std::string& path, const std::string& keys) {
  std::ifstream in(path);
  if (!in) return;
  std::stringstream text;
  text << in.rdbuf();
  std::string s = text.str();
  const std::size_t at = s.find("\"summary\": {");
  if (at == std::string::npos) return;
  // Drop the keys of an earlier merge, then add these after the brace.
  for (const char* key : {"ara_w128_face_min", "dominant_dir_err_deg_face_max", "face_ms_median", "face_estimates_min",
                          "ara_w128_face_ceiling_min", "dominant_dir_err_deg_face_ceiling_max"}) {
    const std::size_t k = s.find(std::string("\"") + key + "\"");
    if (k == std::string::npos) continue;
    const std::size_t end = s.find_first_of(",}", k);
    s.erase(k, (s[end] == ',' ? end + 1 : end) - k);
  }
  s.insert(at + std::string("\"summary\": {").size(), "\n    " + keys + ",");
  std::ofstream(path) << s;
}

}  // namespace

int main(int argc, char** argv) {
  std::string out = "build/bench/lighting_face.json", merge = "build/bench/lighting.json";
  int finish_after = 90, every = 3;
  double band2_ridge = -1;  // < 0: the library's default
  std::vector<std::string> bags;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc)
      out = argv[++i];
    else if (a == "--merge" && i + 1 < argc)
      merge = argv[++i];
    else if (a == "--finish-after" && i + 1 < argc)
      finish_after = std::stoi(argv[++i]);
    else if (a == "--every" && i + 1 < argc)
      every = std::max(1, std::stoi(argv[++i]));
    else if (a == "--band2-ridge" && i + 1 < argc)
      band2_ridge = std::stod(argv[++i]);
    else if (!a.empty() && a[0] == '-') {
      std::cerr << "bench_face_lighting: unknown option " << a << "\n";
      return 2;
    } else
      bags.push_back(a);
  }
  if (bags.empty()) {
    std::cerr << "usage: bench_face_lighting [--out JSON] [--merge JSON] [--finish-after N] [--every N] SCAN_BAG...\n";
    return 2;
  }
  try {
    std::vector<Result> results;
    double ara_min = 1, dir_max = 0, ceiling_ara_min = 1, ceiling_dir_max = 0;
    int estimates_min = 1 << 30;
    std::vector<double> ms;
    std::printf("%-9s %-7s %9s %10s %14s %8s   %s\n", "head", "env", "estimates", "ARA", "light dir err", "ms",
                "ceiling: ARA / dir err (true SH shading at the model's normals)");
    for (const std::string& bag : bags) {
      const Result r = run(bag, finish_after, every, band2_ridge);
      std::printf("%-9s %-7s %9d %9.1f%% %13.1f° %8.2f   %.1f%% / %.1f°\n", r.head.c_str(), r.environment.c_str(),
                  r.estimates, 100 * r.ara_median, r.dir_err_median, r.ms_median, 100 * r.ceiling_ara_median,
                  r.ceiling_dir_err_median);
      std::fflush(stdout);
      ara_min = std::min(ara_min, r.estimates ? r.ara_median : -1e9);
      dir_max = std::max(dir_max, r.estimates ? r.dir_err_median : 180.0);
      estimates_min = std::min(estimates_min, r.estimates);
      ceiling_ara_min = std::min(ceiling_ara_min, std::isfinite(r.ceiling_ara_median) ? r.ceiling_ara_median : -1e9);
      ceiling_dir_max =
          std::max(ceiling_dir_max, std::isfinite(r.ceiling_dir_err_median) ? r.ceiling_dir_err_median : 180.0);
      if (std::isfinite(r.ms_median)) ms.push_back(r.ms_median);
      results.push_back(r);
    }
    std::ostringstream keys;
    keys << "\"ara_w128_face_min\": " << num(ara_min) << ", \"dominant_dir_err_deg_face_max\": " << num(dir_max)
         << ", \"face_ms_median\": " << num(median(ms)) << ", \"face_estimates_min\": " << estimates_min
         << ", \"ara_w128_face_ceiling_min\": " << num(ceiling_ara_min)
         << ", \"dominant_dir_err_deg_face_ceiling_max\": " << num(ceiling_dir_max);
    std::ofstream json(out);
    if (!json) throw std::runtime_error("cannot write " + out);
    json << "{\n  \"summary\": {" << keys.str() << "},\n  \"recordings\": [";
    for (std::size_t i = 0; i < results.size(); ++i)
      json << (i ? ",\n" : "\n") << "    {\"bag\": \"" << results[i].bag << "\", \"head\": \"" << results[i].head
           << "\", \"environment\": \"" << results[i].environment << "\", \"estimates\": " << results[i].estimates
           << ", \"ara_median\": " << num(results[i].ara_median)
           << ", \"dominant_dir_err_deg_median\": " << num(results[i].dir_err_median)
           << ", \"ms_median\": " << num(results[i].ms_median)
           << ", \"ceiling_ara_median\": " << num(results[i].ceiling_ara_median)
           << ", \"ceiling_dominant_dir_err_deg_median\": " << num(results[i].ceiling_dir_err_median) << "}";
    json << "\n  ]\n}\n";
    json.close();
    mergeSummary(merge, keys.str());
    std::printf("\n%s\nwrote %s (and its summary into %s)\n", keys.str().c_str(), out.c_str(), merge.c_str());
  } catch (const std::exception& e) {
    std::cerr << "bench_face_lighting: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
