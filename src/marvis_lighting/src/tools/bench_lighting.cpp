// bench_lighting: SH estimation from mirror-ball images derived from real HDR environments,
// against the exact coefficients of each environment. For every probe and crop size w:
// the average relative accuracy (ARA, the seed's measure) of the linear (no clipping) and
// of the 8-bit webcam image (exposure to 18 % mean, clipping, gamma 2.2), the irradiance
// error over the sphere of normals, and the time per 8-bit image.
// Scored independently as well: probes ray-traced by probe_raytracer (a pinhole camera
// 0.45 m from a 5 cm chrome ball, sharing no code with the estimator), found and cropped by
// the ball detector as the nodelet does, against SH computed apart from the estimator
// (direct numerical projection of each HDR, closed forms of analytic environments).
// Usage: bench_lighting [--data DIR] [--out build/bench/lighting.json]
#include "marvis_lighting/ball_detector.hpp"
#include "marvis_lighting/environment_map.hpp"
#include "marvis_lighting/hdr_bracket.hpp"
#include "marvis_lighting/light_probe.hpp"
#include "marvis_lighting/mirror_ball.hpp"
#include "marvis_lighting/perspective_probe.hpp"
#include "marvis_lighting/probe_estimator.hpp"
#include "probe_raytracer.hpp"
#include "reference_sh.hpp"

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>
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

// --- independent study -------------------------------------------------------------------

// The seed's ARA on grey coefficients; a coefficient whose truth is exactly 0 (analytic
// environments) is scored against |L_00| instead, the scale of the environment.
double independentAra(const probe_rt::Sh9& est, const probe_rt::Sh9& truth) {
  const Eigen::Vector3d lum(0.2126, 0.7152, 0.0722);
  double sum = 0;
  for (int i = 0; i < 9; ++i) {
    const double e = lum.dot(est[i]), t = lum.dot(truth[i]);
    sum += 1.0 - std::abs(e - t) / (t != 0 ? std::abs(t) : std::abs(lum.dot(truth[0])));
  }
  return sum / 9;
}

probe_rt::Sh9 toSh9(const ShCoefficients& sh) {
  probe_rt::Sh9 out;
  for (int i = 0; i < 9; ++i) out[i] = sh.rgb[i];
  return out;
}

double meanLuminance(const probe_rt::LatLongMap& map) {
  const Eigen::Vector3d lum(0.2126, 0.7152, 0.0722);
  double sum = 0, weight = 0;
  for (int y = 0; y < map.rgb.rows; ++y) {
    const double w = std::sin(M_PI * (y + 0.5) / map.rgb.rows);
    for (int x = 0; x < map.rgb.cols; ++x) {
      const cv::Vec3f& p = map.rgb.at<cv::Vec3f>(y, x);
      sum += w * lum.dot(Eigen::Vector3d(p[0], p[1], p[2]));
      weight += w;
    }
  }
  return sum / weight;
}

struct IndependentRow {
  std::string env;
  int w;
  double ara_linear, ara_ldr;   // the estimator told the camera's intrinsics (perspective tables)
  double ara_linear_ortho;      // the estimator without them (orthographic tables)
  double ara_linear_true_ball;  // perspective tables, cropped at the true outline (no detector error)
  Circle ball;                  // as detected
  double ball_error_px = 0;     // largest of the centre's and the radius' errors
};

double circleError(const Circle& found, const Eigen::Vector3d& truth) {
  return std::max({std::abs(found.x - truth.x()), std::abs(found.y - truth.y()), std::abs(found.radius - truth.z())});
}

// One ray-traced probe through the nodelet's steps: detection on the 8-bit frame, crop at
// the detected circle, estimation (the linear frame cropped at the same circle for "no
// clipping"); exposure brings the environment's mean to 18 % grey.
IndependentRow scoreProbe(const std::string& name, const cv::Mat& linear, double exposure, int w,
                          const probe_rt::ProbeScene& scene, const probe_rt::Sh9& truth) {
  const PinholeCamera& camera = scene.camera;
  const cv::Mat ldr = probe_rt::toWebcam8(linear, exposure);
  ProbeEstimatorParams params;
  params.w = w;
  params.camera = camera;
  ProbeEstimator estimator(params);
  std::string why;
  const auto est = estimator.update(ldr, why);
  IndependentRow row{name, w, 0, 0, 0, 0, {}, 0};
  if (!est) {
    std::fprintf(stderr, "%s w=%d: %s\n", name.c_str(), w, why.c_str());
    return row;
  }
  row.ball = est->ball;
  probe_rt::Sh9 sh_ldr = toSh9(est->sh);
  for (auto& c : sh_ldr) c /= exposure;
  row.ara_ldr = independentAra(sh_ldr, truth);
  const cv::Mat crop = cropBall(linear, est->ball, w);
  row.ara_linear = independentAra(toSh9(estimateShLinear(crop, estimator.tableFor(est->ball))), truth);
  row.ara_linear_ortho = independentAra(toSh9(estimateShLinear(crop, makeProbeTable(w))), truth);
  const Eigen::Vector3d outline = probe_rt::silhouette(scene);
  const Circle true_ball{outline.x(), outline.y(), outline.z()};
  row.ara_linear_true_ball =
      independentAra(toSh9(estimateShLinear(cropBall(linear, true_ball, w), estimator.tableFor(true_ball))), truth);
  row.ball_error_px = circleError(row.ball, outline);
  return row;
}

// Analytic environments, defined on camera-frame directions, with their SH in closed form.
struct AnalyticCase {
  std::string name;
  std::function<Eigen::Vector3d(const Eigen::Vector3d&)> radiance;  // of a camera-frame direction
  probe_rt::Sh9 truth;
};

std::vector<AnalyticCase> analyticCases() {
  using probe_rt::Sh9;
  const Eigen::Vector3d white(1, 1, 1);
  std::vector<AnalyticCase> cases;
  cases.push_back({"constant", [white](const Eigen::Vector3d&) { return white; }, probe_rt::constantSh(white)});
  auto band_limited = [](const std::string& name, const Sh9& sh) {
    return AnalyticCase{name, [sh](const Eigen::Vector3d& d) { return probe_rt::evaluate(sh, d); }, sh};
  };
  Sh9 y21 = probe_rt::constantSh(white);
  for (int i = 1; i < 9; ++i) y21[i].setZero();
  y21[7] = white;  // 1 + Y_2^1 stays positive
  cases.push_back(band_limited("Y00+Y21", y21));
  Sh9 nine = probe_rt::constantSh(1.5 * white);
  const double c[9] = {0, 0.5, -0.4, 0.3, 0.25, -0.2, 0.3, 0.2, -0.25};
  for (int i = 1; i < 9; ++i) nine[i] = c[i] * white;
  cases.push_back(band_limited("all nine", nine));
  // Small lights (10 deg caps) over a dim ambient: one towards the camera's upper left, one
  // behind the ball, seen near the rim.
  const double cap_radius = 10 * M_PI / 180, ambient = 0.2, power = 50;
  for (const auto& [name, dir] :
       {std::pair<std::string, Eigen::Vector3d>{"cap front", Eigen::Vector3d(-0.5, -0.6, -0.62)},
        {"cap behind", Eigen::Vector3d(0.3, -0.35, 0.89)}}) {
    const Eigen::Vector3d s = dir.normalized();
    Sh9 truth = probe_rt::capSh(s, cap_radius, power * white);
    truth[0] += probe_rt::constantSh(ambient * white)[0];
    cases.push_back(
        {name,
         [=](const Eigen::Vector3d& d) { return (ambient + (d.dot(s) > std::cos(cap_radius) ? power : 0.0)) * white; },
         truth});
  }
  return cases;
}

probe_rt::ProbeScene independentScene(const Eigen::Matrix3d& R_env_camera) {
  probe_rt::ProbeScene scene;  // 1280x720, f = 1000 px, ball 5 cm at 0.45 m, off the axis
  scene.R_env_camera = R_env_camera;
  return scene;
}

const int kWidths[] = {256, 192, 128, 64, 16};

std::vector<IndependentRow> independentHdrs(const std::string& data, const Eigen::Matrix3d& R) {
  std::vector<IndependentRow> rows;
  for (const std::string probe : {"grace", "uffizi", "pisa", "ennis", "wells"}) {
    const probe_rt::LatLongMap env = probe_rt::readLatLong(data + "/probes/" + probe + ".hdr");
    const probe_rt::Sh9 truth = probe_rt::project(env, R);
    const double mean = meanLuminance(env);
    probe_rt::ProbeScene scene = independentScene(R);
    scene.wall = Eigen::Vector3d::Constant(0.1 * mean);  // a dim grey wall behind the ball
    const cv::Mat linear = probe_rt::renderProbe(env, scene);
    for (int w : kWidths) {
      rows.push_back(scoreProbe(probe, linear, 0.18 / mean, w, scene, truth));
    }
  }
  return rows;
}

std::vector<IndependentRow> independentAnalytic(const Eigen::Matrix3d& R) {
  std::vector<IndependentRow> rows;
  const Eigen::Matrix3d R_camera_env = R.transpose();
  for (const AnalyticCase& c : analyticCases()) {
    const probe_rt::LatLongMap env =
        probe_rt::tabulate(1024, [&](const Eigen::Vector3d& d) { return c.radiance(R_camera_env * d); });
    const double mean = meanLuminance(env);
    probe_rt::ProbeScene scene = independentScene(R);
    scene.wall = Eigen::Vector3d::Constant(0.1 * mean);
    const cv::Mat linear = probe_rt::renderProbe(env, scene);
    for (int w : kWidths) {
      rows.push_back(scoreProbe(c.name, linear, 0.18 / mean, w, scene, c.truth));
    }
  }
  return rows;
}

void printIndependent(const char* title, const std::vector<IndependentRow>& rows) {
  std::printf("\n%s\n%-11s %4s %12s %12s %14s %14s %26s %9s\n", title, "environment", "w", "ARA linear", "ARA 8-bit",
              "linear, ortho", "linear, true", "detected ball (x, y, r)", "error px");
  for (const IndependentRow& r : rows)
    std::printf("%-11s %4d %11.2f%% %11.2f%% %13.2f%% %13.2f%%    (%.2f, %.2f, %.2f) %9.2f\n", r.env.c_str(), r.w,
                100 * r.ara_linear, 100 * r.ara_ldr, 100 * r.ara_linear_ortho, 100 * r.ara_linear_true_ball, r.ball.x,
                r.ball.y, r.ball.radius, r.ball_error_px);
}

double minAt128(const std::vector<IndependentRow>& rows, double IndependentRow::*ara) {
  double m = 1;
  for (const IndependentRow& r : rows)
    if (r.w == 128) m = std::min(m, r.*ara);
  return m;
}

void writeIndependent(std::ostream& json, const char* key, const std::vector<IndependentRow>& rows) {
  json << ",\n  \"" << key << "\": [";
  for (std::size_t i = 0; i < rows.size(); ++i)
    json << (i ? ",\n" : "\n") << "    {\"env\": \"" << rows[i].env << "\", \"w\": " << rows[i].w
         << ", \"ara_linear\": " << rows[i].ara_linear << ", \"ara_ldr\": " << rows[i].ara_ldr
         << ", \"ara_linear_orthographic\": " << rows[i].ara_linear_ortho
         << ", \"ara_linear_true_ball\": " << rows[i].ara_linear_true_ball << ", \"ball\": [" << rows[i].ball.x << ", "
         << rows[i].ball.y << ", " << rows[i].ball.radius << "], \"ball_error_px\": " << rows[i].ball_error_px << "}";
  json << "\n  ]";
}

// --- exposure bracketing (issue 17) ------------------------------------------------------

// The direction of a grey SH's band-1 vector, towards the light (probe_rt's basis order:
// (1,-1) ~ y, (1,0) ~ z, (1,1) ~ x), computed apart from the estimator's dominantLight.
Eigen::Vector3d band1Direction(const probe_rt::Sh9& sh) {
  const Eigen::Vector3d lum(0.2126, 0.7152, 0.0722);
  return Eigen::Vector3d(lum.dot(sh[3]), lum.dot(sh[1]), lum.dot(sh[2])).normalized();
}

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / M_PI;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

std::string jsonList(const std::vector<double>& v) {
  std::ostringstream out;
  out << "[";
  for (std::size_t i = 0; i < v.size(); ++i) out << (i ? ", " : "") << v[i];
  return out.str() + "]";
}

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

constexpr double kProbeNoise = 0.004;  // linear units, as the recordings' probe camera
constexpr double kBracketStops = 4.5;  // between exposures, down from the metered one

// The camera's response, recovered once from a bracket of the room (the wells panorama seen
// by the webcam: five exposures two stops apart around the metered one, with noise), as a
// user calibrates once; every environment's bracket is merged with it.
ResponseCurve calibrateOnce(const std::string& data, double& max_rel_error) {
  const probe_rt::LatLongMap room = probe_rt::readLatLong(data + "/probes/wells.hdr");
  cv::Mat small;
  cv::resize(room.rgb, small, cv::Size(640, 320), 0, 0, cv::INTER_AREA);
  const double metered = 0.18 / meanLuminance(room);
  std::vector<cv::Mat> frames;
  std::vector<double> exposures;
  for (int k = -2; k <= 2; ++k) {
    exposures.push_back(metered * std::pow(2.0, 2 * k));
    frames.push_back(probe_rt::toWebcam8(small, exposures.back(), 2.2, kProbeNoise, 100 + k));
  }
  const ResponseCurve r = ResponseCurve::calibrate(frames, exposures);
  max_rel_error = 0;
  for (int v = 20; v <= 250; ++v)
    for (int c = 0; c < 3; ++c)
      max_rel_error = std::max(max_rel_error, std::abs(r.inverse[v][c] / std::pow(v / 255.0, 2.2) - 1));
  return r;
}

struct BracketRow {
  std::string env;
  int frames;  // 1: the metered frame alone (8-bit, noise)
  bool ok = false;
  double ara = 0, dir_err_deg = 0;  // as the nodelet estimates: detected ball, recovered response
  // Where the rest is lost: merged at the true outlines, and also with the true response.
  double ara_true_outline = 0, ara_true_outline_response = 0;
  double merge_ms = 0, estimate_ms = 0;  // the merge; the projection after it
  // Where the estimator placed the ball in each frame (longest exposure first) against the truth.
  std::vector<double> centre_err_px, radius_err_px;
};

// Brackets of a ray-traced probe: frame k exposed metered / 2^(4.5 k), the ball moving by about
// a pixel per frame (a rig that is knocked), found by the estimator as the nodelet does.
std::vector<BracketRow> bracketStudy(const std::string& data, const Eigen::Matrix3d& R, const ResponseCurve& response) {
  std::vector<BracketRow> rows;
  for (const std::string probe : {"grace", "uffizi", "pisa", "ennis", "wells"}) {
    const probe_rt::LatLongMap env = probe_rt::readLatLong(data + "/probes/" + probe + ".hdr");
    const probe_rt::Sh9 truth = probe_rt::project(env, R);
    const double mean = meanLuminance(env), metered = 0.18 / mean;
    probe_rt::ProbeScene scene = independentScene(R);
    scene.wall = Eigen::Vector3d::Constant(0.1 * mean);
    std::vector<cv::Mat> frames;
    std::vector<double> exposures;
    std::vector<Circle> outlines;
    for (int k = 0; k < 5; ++k) {
      probe_rt::ProbeScene moved = scene;
      moved.ball_centre += k * Eigen::Vector3d(0.0006, -0.0004, 0.0003);
      exposures.push_back(metered * std::pow(2.0, -kBracketStops * k));
      frames.push_back(
          probe_rt::toWebcam8(probe_rt::renderProbe(env, moved), exposures.back(), 2.2, kProbeNoise, 7 + k));
      const Eigen::Vector3d o = probe_rt::silhouette(moved);
      outlines.push_back(Circle{o.x(), o.y(), o.z()});
    }
    const PinholeCamera& camera = scene.camera;
    for (int n : {1, 3, 5}) {
      ProbeEstimatorParams params;
      params.w = 128;
      params.camera = camera;
      params.bracket_size = n > 1 ? n : 0;
      ProbeEstimator estimator(params);
      estimator.setResponse(response);
      BracketRow row{probe, n};
      std::string why;
      const std::vector<cv::Mat> bracket(frames.begin(), frames.begin() + n);
      const std::vector<double> times(exposures.begin(), exposures.begin() + n);
      std::optional<ProbeEstimate> est =
          n == 1 ? estimator.update(frames[0], why) : estimator.updateBracket(bracket, times, why);
      if (!est) {
        std::fprintf(stderr, "%s, %d exposures: %s\n", probe.c_str(), n, why.c_str());
        rows.push_back(row);
        continue;
      }
      if (n == 1)
        for (auto& c : est->sh.rgb) c /= exposures[0];
      const probe_rt::Sh9 sh = toSh9(est->sh);
      row.ok = true;
      row.ara = independentAra(sh, truth);
      row.dir_err_deg = angleDeg(band1Direction(sh), band1Direction(truth));
      if (n == 1) {
        rows.push_back(row);
        continue;
      }
      const std::vector<Circle> true_balls(outlines.begin(), outlines.begin() + n);
      for (int k = 0; k < n; ++k) {
        const Circle &found = est->bracket_balls[k], &truth_k = true_balls[k];
        row.centre_err_px.push_back(std::hypot(found.x - truth_k.x, found.y - truth_k.y));
        row.radius_err_px.push_back(found.radius - truth_k.radius);
      }
      const ProbeTable& table = estimator.tableFor(meanBall(true_balls));
      row.ara_true_outline = independentAra(
          toSh9(estimateShLinear(mergeBracketCrop(bracket, times, true_balls, response, 128), table)), truth);
      row.ara_true_outline_response =
          independentAra(toSh9(estimateShLinear(
                             mergeBracketCrop(bracket, times, true_balls, ResponseCurve::fromGamma(2.2), 128), table)),
                         truth);
      std::vector<double> merge_ms, estimate_ms;  // the merge and the projection, timed apart
      for (int rep = 0; rep < 20; ++rep) {
        auto t0 = std::chrono::steady_clock::now();
        const cv::Mat radiance = mergeBracketCrop(bracket, times, true_balls, response, 128);
        merge_ms.push_back(msSince(t0));
        t0 = std::chrono::steady_clock::now();
        volatile double sink = estimateShLinear(radiance, table).rgb[0].x();
        (void)sink;
        estimate_ms.push_back(msSince(t0));
      }
      row.merge_ms = median(merge_ms);
      row.estimate_ms = median(estimate_ms);
      rows.push_back(row);
    }
  }
  return rows;
}

}  // namespace

int main(int argc, char** argv) {
  std::string data = "../shared/data", out = "build/bench/lighting.json";
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--data")
      data = argv[i + 1];
    else if (a == "--out")
      out = argv[i + 1];
    else {
      std::cerr << "usage: bench_lighting [--data DIR] [--out JSON]\n";
      return 2;
    }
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
    std::printf("\nball detection + crop (640x480, tracked): %.2f ms median, found in %d of 60 frames\n", detect_median,
                found);
    const std::vector<IndependentRow> hdr_rows = independentHdrs(data, R);
    const std::vector<IndependentRow> analytic_rows = independentAnalytic(R);
    const Eigen::Vector3d expected_ball = probe_rt::silhouette(independentScene(R));
    const PinholeCamera cam = independentScene(R).camera;
    const auto t_table = std::chrono::steady_clock::now();
    makePerspectiveProbeTable(128, cam, Circle{expected_ball.x(), expected_ball.y(), expected_ball.z()});
    const double table_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_table).count();
    double response_error = 0;
    const ResponseCurve response = calibrateOnce(data, response_error);
    const std::vector<BracketRow> bracket_rows = bracketStudy(data, R, response);
    printIndependent(
        "independent: ray-traced probes (pinhole, ball 5 cm at 0.45 m), detector crop, HDR truth by "
        "direct projection",
        hdr_rows);
    printIndependent("independent: analytic environments against closed-form SH", analytic_rows);
    std::printf("true ball outline (%.2f, %.2f, %.2f); perspective table for w = 128 built in %.0f ms\n",
                expected_ball.x(), expected_ball.y(), expected_ball.z(), table_ms);
    std::printf(
        "\nexposure brackets (8-bit, noise %.3f, %.1f stops apart, ball moving ~1 px per frame; response "
        "recovered once, max error %.1f %% over 20..250)\n%-8s %9s %10s %14s %14s %16s %10s %12s  %s\n",
        kProbeNoise, kBracketStops, 100 * response_error, "probe", "exposures", "ARA", "light dir err", "true outline",
        "+true response", "merge ms", "estimate ms", "centre error per frame (px)");
    double ara_b3 = 1, ara_b5 = 1, dir_b3 = 0;
    std::vector<double> b3_estimate_ms, b3_merge_ms;
    for (const BracketRow& r : bracket_rows) {
      std::string placed;
      char px[16];
      for (double e : r.centre_err_px) placed += (std::snprintf(px, sizeof px, " %.2f", e), px);
      std::printf("%-8s %9d %9.2f%% %13.1f° %13.2f%% %15.2f%% %10.2f %12.3f %s%s\n", r.env.c_str(), r.frames,
                  100 * r.ara, r.dir_err_deg, 100 * r.ara_true_outline, 100 * r.ara_true_outline_response, r.merge_ms,
                  r.estimate_ms, placed.c_str(), r.ok ? "" : "  (refused)");
      if (r.frames == 3) {
        ara_b3 = std::min(ara_b3, r.ok ? r.ara : 0.0);
        dir_b3 = std::max(dir_b3, r.ok ? r.dir_err_deg : 180.0);
        b3_estimate_ms.push_back(r.estimate_ms);
        b3_merge_ms.push_back(r.merge_ms);
      }
      if (r.frames == 5) ara_b5 = std::min(ara_b5, r.ok ? r.ara : 0.0);
    }
    std::ofstream json(out);
    if (!json) throw std::runtime_error("cannot write " + out);
    json << "{\n  \"summary\": {\n    \"ara_w128_min\": " << ara128 << ",\n    \"ara_w128_ldr_min\": " << ara128_ldr
         << ",\n    \"ms_w128_median\": " << ms128[ms128.size() / 2]
         << ",\n    \"detect_crop_ms_median\": " << detect_median
         << ",\n    \"ara_w128_independent_min\": " << minAt128(hdr_rows, &IndependentRow::ara_linear)
         << ",\n    \"ara_w128_independent_ldr_min\": " << minAt128(hdr_rows, &IndependentRow::ara_ldr)
         << ",\n    \"ara_w128_independent_orthographic_min\": "
         << minAt128(hdr_rows, &IndependentRow::ara_linear_ortho) << ",\n    \"ara_w128_independent_true_ball_min\": "
         << minAt128(hdr_rows, &IndependentRow::ara_linear_true_ball)
         << ",\n    \"ara_analytic_min\": " << minAt128(analytic_rows, &IndependentRow::ara_linear)
         << ",\n    \"perspective_table_ms_w128\": " << table_ms << ",\n    \"ara_w128_bracket3_min\": " << ara_b3
         << ",\n    \"ara_w128_bracket5_min\": " << ara_b5 << ",\n    \"dominant_dir_err_deg_bracket3_max\": " << dir_b3
         << ",\n    \"bracket3_estimate_ms_median\": " << median(b3_estimate_ms)
         << ",\n    \"bracket3_merge_ms_median\": " << median(b3_merge_ms)
         << ",\n    \"bracket_response_max_rel_error\": " << response_error << "\n  },\n  \"rows\": [";
    for (std::size_t i = 0; i < rows.size(); ++i)
      json << (i ? ",\n" : "\n") << "    {\"probe\": \"" << rows[i].probe << "\", \"w\": " << rows[i].w
           << ", \"ara_linear\": " << rows[i].ara_linear << ", \"ara_ldr\": " << rows[i].ara_ldr
           << ", \"irradiance_rms_linear\": " << rows[i].irradiance_rms_linear
           << ", \"irradiance_rms_ldr\": " << rows[i].irradiance_rms_ldr << ", \"ms\": " << rows[i].ms << "}";
    json << "\n  ]";
    writeIndependent(json, "independent_hdr", hdr_rows);
    writeIndependent(json, "independent_analytic", analytic_rows);
    json << ",\n  \"bracket\": [";
    for (std::size_t i = 0; i < bracket_rows.size(); ++i) {
      const BracketRow& r = bracket_rows[i];
      json << (i ? ",\n" : "\n") << "    {\"env\": \"" << r.env << "\", \"exposures\": " << r.frames
           << ", \"estimated\": " << (r.ok ? "true" : "false") << ", \"ara\": " << r.ara
           << ", \"dominant_dir_err_deg\": " << r.dir_err_deg << ", \"ara_true_outline\": " << r.ara_true_outline
           << ", \"ara_true_outline_true_response\": " << r.ara_true_outline_response
           << ", \"merge_ms\": " << r.merge_ms << ", \"estimate_ms\": " << r.estimate_ms
           << ", \"centre_error_px\": " << jsonList(r.centre_err_px)
           << ", \"radius_error_px\": " << jsonList(r.radius_err_px) << "}";
    }
    json << "\n  ]";
    json << "\n}\n";
    std::printf("\nwrote %s\n", out.c_str());
  } catch (const std::exception& e) {
    std::cerr << "bench_lighting: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
