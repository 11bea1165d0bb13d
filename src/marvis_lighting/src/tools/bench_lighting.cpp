// bench_lighting: SH estimation from mirror-ball images derived from real HDR environments,
// against the exact coefficients of each environment. For every probe and crop size w:
// the average relative accuracy (ARA, the seed's measure) of the linear (no clipping) and
// of the 8-bit webcam image (exposure to 18 % mean, clipping, gamma 2.2), the irradiance
// error over the sphere of normals, and the time per 8-bit image.
// Usage: bench_lighting [--data DIR] [--out build/bench/lighting.json]
#include "marvis_lighting/ball_detector.hpp"
#include "marvis_lighting/environment_map.hpp"
#include "marvis_lighting/light_probe.hpp"
#include "marvis_lighting/mirror_ball.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

using namespace marvis_lighting;

namespace {

struct Row {
  std::string probe;
  int w;
  double ara_linear, ara_ldr, irradiance_rms_linear, irradiance_rms_ldr, ms;
};

// RMS of the relative luminance error of the irradiance over 2000 normals (Fibonacci sphere).
double irradianceError(const ShCoefficients& est, const ShCoefficients& truth) {
  const int n = 2000;
  double sum = 0, ref = 0;
  for (int i = 0; i < n; ++i) {
    const double z = 1 - 2 * (i + 0.5) / n, r = std::sqrt(1 - z * z), phi = i * M_PI * (3 - std::sqrt(5.0));
    const Eigen::Vector3d normal(r * std::cos(phi), r * std::sin(phi), z);
    const Eigen::Vector3d e = irradiance(est, normal), t = irradiance(truth, normal);
    const Eigen::Vector3d lum(0.2126, 0.7152, 0.0722);
    sum += std::pow(lum.dot(e - t), 2);
    ref += std::pow(lum.dot(t), 2);
  }
  return std::sqrt(sum / ref);
}


}  // namespace

int main(int argc, char** argv) {
  std::string data = "../shared/data", out = "build/bench/lighting.json";
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--data") data = argv[i + 1];
    else if (a == "--out") out = argv[i + 1];
    else { std::cerr << "usage: bench_lighting [--data DIR] [--out JSON]\n"; return 2; }
  }
  try {
    // The probe camera looks along the world's +x, turned 35 deg left (as in the recordings).
    const Eigen::Matrix3d optical_to_body = (Eigen::Matrix3d() << 0, 0, 1, -1, 0, 0, 0, -1, 0).finished();
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.61, Eigen::Vector3d::UnitZ()).toRotationMatrix() * optical_to_body;
    const Linearisation lin = Linearisation::inverseGamma(2.2);
    std::vector<Row> rows;
    for (const std::string probe : {"grace", "uffizi", "pisa", "ennis", "wells"}) {
      const EnvironmentMap env = loadEnvironmentMap(data + "/probes/" + probe + ".hdr");
      const ShCoefficients truth = rotated(projectToSh(env), R);
      const double exposure = 0.18 / env.meanLuminance();
      for (int w : {256, 192, 128, 64, 16}) {
        const ProbeTable table = makeProbeTable(w);
        const cv::Mat linear = renderMirrorBall(env, cropView(w, R, 8));
        const ShCoefficients est = estimateShLinear(linear, table);
        const cv::Mat ldr = toLdr8(linear, exposure, 2.2);
        ShCoefficients est_ldr = estimateSh(ldr, table, lin);
        for (auto& c : est_ldr.rgb) c /= exposure;
        std::vector<double> ms;
        for (int k = 0; k < 200; ++k) {
          const auto t0 = std::chrono::steady_clock::now();
          volatile double sink = estimateSh(ldr, table, lin).rgb[0].x();
          (void)sink;
          ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        }
        std::nth_element(ms.begin(), ms.begin() + ms.size() / 2, ms.end());
        rows.push_back({probe, w, averageRelativeAccuracy(est, truth), averageRelativeAccuracy(est_ldr, truth),
                        irradianceError(est, truth), irradianceError(est_ldr, truth), ms[ms.size() / 2]});
      }
    }
    std::printf("\n%-8s %4s %12s %12s %14s %14s %10s\n", "probe", "w", "ARA linear", "ARA 8-bit", "E rms linear",
                "E rms 8-bit", "ms/image");
    double ara128 = 1, ara128_ldr = 1;
    std::vector<double> ms128;
    for (const Row& r : rows) {
      std::printf("%-8s %4d %11.2f%% %11.2f%% %13.3f%% %13.3f%% %10.4f\n", r.probe.c_str(), r.w, 100 * r.ara_linear,
                  100 * r.ara_ldr, 100 * r.irradiance_rms_linear, 100 * r.irradiance_rms_ldr, r.ms);
      if (r.w == 128) {
        ara128 = std::min(ara128, r.ara_linear);
        ara128_ldr = std::min(ara128_ldr, r.ara_ldr);
        ms128.push_back(r.ms);
      }
    }
    std::nth_element(ms128.begin(), ms128.begin() + ms128.size() / 2, ms128.end());

    // Detection and crop, reported apart: a 640x480 webcam frame with the ball at r = 150 px,
    // tracked from frame to frame as the node does.
    const EnvironmentMap wells = loadEnvironmentMap(data + "/probes/wells.hdr");
    MirrorBallView view;
    view.R_env_camera = R;
    const cv::Mat frame = toLdr8(renderMirrorBall(wells, view), 0.18 / wells.meanLuminance(), 2.2, 0.004, 1);
    BallDetector detector;
    std::vector<double> detect_ms;
    int found = 0;
    for (int k = 0; k < 60; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto ball = detector.detect(frame);
      if (ball) cropBall(frame, *ball, 128), ++found;
      detect_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    std::nth_element(detect_ms.begin(), detect_ms.begin() + detect_ms.size() / 2, detect_ms.end());
    const double detect_median = detect_ms[detect_ms.size() / 2];
    std::printf("\nball detection + crop (640x480, tracked): %.2f ms median, found in %d of 60 frames\n",
                detect_median, found);
    std::ofstream json(out);
    if (!json) throw std::runtime_error("cannot write " + out);
    json << "{\n  \"summary\": {\n    \"ara_w128_min\": " << ara128 << ",\n    \"ara_w128_ldr_min\": " << ara128_ldr
         << ",\n    \"ms_w128_median\": " << ms128[ms128.size() / 2]
         << ",\n    \"detect_crop_ms_median\": " << detect_median << "\n  },\n  \"rows\": [";
    for (std::size_t i = 0; i < rows.size(); ++i)
      json << (i ? ",\n" : "\n") << "    {\"probe\": \"" << rows[i].probe << "\", \"w\": " << rows[i].w
           << ", \"ara_linear\": " << rows[i].ara_linear << ", \"ara_ldr\": " << rows[i].ara_ldr
           << ", \"irradiance_rms_linear\": " << rows[i].irradiance_rms_linear
           << ", \"irradiance_rms_ldr\": " << rows[i].irradiance_rms_ldr << ", \"ms\": " << rows[i].ms << "}";
    json << "\n  ]\n}\n";
    std::printf("\nwrote %s\n", out.c_str());
  } catch (const std::exception& e) {
    std::cerr << "bench_lighting: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
