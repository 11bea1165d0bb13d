// bench_head_pose: accuracy and time of the tracker's global head-pose estimator
// (marvis_tracking::HeadPoseEstimator) on noisy Kinect frames of the real heads.
//  - reference model: points and outward normals of the true skin in the head frame, ray cast
//    orthographically from directions around the front half of the head (what a camera in
//    front sees; in the tracker the model comes from the TSDF instead);
//  - frames: every Nth of the `live`, `fast` and `leave` scripts, pre-processed as the
//    tracker does (mm to m, bilateral filter, cut beyond 1.3 m, vertex and normal maps);
//  - evaluated: frames whose face is turned at most 60 deg from the camera and whose head is
//    in view (at least --min-head-px head pixels with depth); a failure is no answer, or one
//    more than 15 deg or 20 mm (head centre) off. Frames without the head (the `leave` script)
//    count false answers.
// Usage: bench_head_pose [--data DIR] [--out JSON] [--every N] [--heads a,b] [--scripts a,b]
//                        [--face-roi] [--threads N (estimator's OpenMP threads, default 1)]
//                        [--model-error-mm S]
//  --face-roi: pass the Haar face box (marvis_tracking::FaceDetector on the colour frame) as the hint;
//  --model-error-mm: displace the model's points along their normals by a smooth random field of
//    this RMS (waves of 4-12 cm), a stand-in for the reconstruction error of a TSDF model.
#include "marvis_sim/recording.hpp"
#include "marvis_tracking/depth_preprocessing.hpp"
#include "marvis_tracking/face_detector.hpp"
#include "marvis_tracking/head_pose_estimator.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <ctime>
#include <sstream>
#include <string>
#include <vector>

using namespace marvis_sim;
namespace mt = marvis_tracking;

namespace {

struct Options {
  std::string data = "../shared/data", out = "build/bench/head_pose.json";
  int every = 5, min_head_px = 3000, threads = 1;  // one core: the figure the issue asks for
  bool face_roi = false;
  double model_error_mm = 0;
  std::vector<std::string> heads{"headsq", "chris_t1"}, scripts{"live", "fast", "leave"};
};

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
      return argv[++i];
    };
    if (a == "--data")
      o.data = value();
    else if (a == "--out")
      o.out = value();
    else if (a == "--every")
      o.every = std::max(1, std::stoi(value()));
    else if (a == "--min-head-px")
      o.min_head_px = std::stoi(value());
    else if (a == "--threads")
      o.threads = std::stoi(value());
    else if (a == "--heads")
      o.heads = split(value());
    else if (a == "--scripts")
      o.scripts = split(value());
    else if (a == "--face-roi")
      o.face_roi = true;
    else if (a == "--model-error-mm")
      o.model_error_mm = std::stod(value());
    else
      throw std::invalid_argument("unknown argument '" + a + "'");
  }
  return o;
}

RecordingConfig configFor(const Options& o, const std::string& head, const std::string& script) {
  const HeadPreset* p = findHeadPreset(head);
  if (!p) throw std::invalid_argument("unknown head '" + head + "'");
  RecordingConfig c;
  c.volume_path = o.data + "/volumes/" + p->file;
  c.iso_value = p->iso;
  c.anatomy = p->anatomy;
  c.environment_path = o.data + "/probes/wells.hdr";
  c.face_photo_path = o.data + "/faces/astronaut.png";
  c.motion.script = script;
  c.motion.seed = 1;
  return c;
}

// Skin points and outward normals (head frame) seen by orthographic cameras at yaw -80..80
// and pitch -50..50 deg around the face, one point per `spacing` of each view.
void referenceModel(const HeadModel& head, double spacing, std::vector<Eigen::Vector3f>& points,
                    std::vector<Eigen::Vector3f>& normals) {
  const Eigen::AlignedBox3d box = head.skinBounds();
  const Eigen::Vector3d centre = box.center();
  const double radius = 0.5 * box.sizes().norm() + 0.01;
  const int n = int(std::ceil(2 * radius / spacing));
  std::vector<Eigen::Vector3d> views;
  for (int yaw = -80; yaw <= 80; yaw += 20)
    for (int pitch = -50; pitch <= 50; pitch += 25) {
      const double y = yaw * M_PI / 180, p = pitch * M_PI / 180;
      views.emplace_back(std::cos(p) * std::cos(y), std::cos(p) * std::sin(y), std::sin(p));  // towards the viewer
    }
  std::vector<std::vector<Eigen::Vector3f>> hit_points(views.size()), hit_normals(views.size());
#pragma omp parallel for schedule(dynamic)
  for (int v = 0; v < int(views.size()); ++v) {
    const Eigen::Vector3d w = views[v];
    const Eigen::Vector3d a =
        w.cross(std::abs(w.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitY()).normalized();
    const Eigen::Vector3d b = w.cross(a);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const Eigen::Vector3d origin =
            centre + radius * w + (-radius + (i + 0.5) * spacing) * a + (-radius + (j + 0.5) * spacing) * b;
        double t;
        Eigen::Vector3d normal;
        if (!head.intersect(origin, -w, 0.0, 2 * radius, t, normal)) continue;
        hit_points[v].push_back((origin - t * w).cast<float>());
        hit_normals[v].push_back(normal.cast<float>());
      }
  }
  for (std::size_t v = 0; v < views.size(); ++v) {
    points.insert(points.end(), hit_points[v].begin(), hit_points[v].end());
    normals.insert(normals.end(), hit_normals[v].begin(), hit_normals[v].end());
  }
}

// Smooth distortion of the model: each point moves along its normal by a sum of three plane
// waves with random directions, wavelengths (4-12 cm) and phases, scaled to an RMS of rms_m.
void distortModel(std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals, double rms_m) {
  if (rms_m <= 0) return;
  std::mt19937 rng(11);
  std::normal_distribution<double> gauss;
  std::uniform_real_distribution<double> uniform(0, 1);
  struct Wave {
    Eigen::Vector3d k;
    double phase;
  };
  std::vector<Wave> waves;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d dir = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
    waves.push_back({dir * (2 * M_PI / (0.04 + 0.08 * uniform(rng))), 2 * M_PI * uniform(rng)});
  }
  // Each wave has variance 1/2: three of them sum to 3/2.
  const double scale = rms_m / std::sqrt(1.5);
  for (std::size_t i = 0; i < points.size(); ++i) {
    double d = 0;
    for (const Wave& w : waves) d += std::sin(w.k.dot(points[i].cast<double>()) + w.phase);
    points[i] += float(scale * d) * normals[i];
  }
}

// CPU time of the calling thread: with one estimator thread, the estimate's cost undisturbed
// by other processes on a shared machine (wall time is reported beside it).
double threadCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}
double percentile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, std::size_t(q * (v.size() - 1) + 0.5))];
}
std::string num(double x) {
  if (!std::isfinite(x)) return "null";
  char b[32];
  std::snprintf(b, sizeof(b), "%.4g", x);
  return b;
}

struct Figures {
  std::string head, script;
  int frames = 0, evaluated = 0, turned_away = 0, out_of_view = 0, no_answer = 0, failures = 0;
  int absent = 0, false_answers = 0;
  std::vector<double> rot_deg, centre_mm, ms, cpu_ms, inlier_ratio;  // evaluated frames with an answer
  double train_ms = 0;
  std::size_t model_points = 0, model_samples = 0;
  std::vector<std::string> failed;  // "frame: rotation deg, centre mm, inlier ratio, model support" of wrong answers
};

std::string json(const Figures& f) {
  std::ostringstream s;
  s << "{\"head\": \"" << f.head << "\", \"script\": \"" << f.script << "\", \"frames\": " << f.frames
    << ", \"evaluated\": " << f.evaluated << ", \"skipped_turned_away\": " << f.turned_away
    << ", \"skipped_out_of_view\": " << f.out_of_view << ", \"no_answer\": " << f.no_answer
    << ", \"failures\": " << f.failures
    << ", \"success_ratio\": " << num(f.evaluated ? 1.0 - double(f.failures) / f.evaluated : NAN)
    << ", \"rot_err_deg_median\": " << num(median(f.rot_deg))
    << ", \"rot_err_deg_p90\": " << num(percentile(f.rot_deg, 0.9))
    << ", \"centre_err_mm_median\": " << num(median(f.centre_mm))
    << ", \"centre_err_mm_p90\": " << num(percentile(f.centre_mm, 0.9)) << ", \"ms_median\": " << num(median(f.ms))
    << ", \"ms_max\": " << num(percentile(f.ms, 1.0)) << ", \"cpu_ms_median\": " << num(median(f.cpu_ms))
    << ", \"cpu_ms_max\": " << num(percentile(f.cpu_ms, 1.0))
    << ", \"inlier_ratio_median\": " << num(median(f.inlier_ratio)) << ", \"head_absent_frames\": " << f.absent
    << ", \"false_answers_head_absent\": " << f.false_answers << ", \"train_ms\": " << num(f.train_ms)
    << ", \"model_points\": " << f.model_points << ", \"model_samples\": " << f.model_samples
    << ", \"wrong_answers\": [";
  for (std::size_t i = 0; i < f.failed.size(); ++i) s << (i ? ", " : "") << "\"" << f.failed[i] << "\"";
  s << "]}";
  return s.str();
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Options o = parse(argc, argv);
    std::vector<Figures> all;
    mt::HeadPoseEstimatorParams params;
    params.threads = o.threads;
    for (const std::string& head : o.heads) {
      mt::HeadPoseEstimator estimator(params);
      double train_ms = 0;
      std::size_t model_points = 0;
      for (const std::string& script : o.scripts) {
        RecordingGenerator gen(configFor(o, head, script));
        if (!estimator.trained()) {
          std::vector<Eigen::Vector3f> points, normals;
          referenceModel(gen.head(), 0.0025, points, normals);
          distortModel(points, normals, o.model_error_mm / 1000);
          const auto t0 = std::chrono::steady_clock::now();
          estimator.train(points, normals);
          train_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
          model_points = points.size();
          std::printf("bench_head_pose: %s: model of %zu points (%zu voting samples), trained in %.0f ms\n",
                      head.c_str(), points.size(), estimator.modelSampleCount(), train_ms);
        }
        const Eigen::Vector3d centre_model = estimator.modelCentre().cast<double>();
        Figures f;
        f.head = head;
        f.script = script;
        f.train_ms = train_ms;
        f.model_points = model_points;
        f.model_samples = estimator.modelSampleCount();
        const LensCamera& cam = gen.config().camera;
        const marvis::PinholeCameraf K = cam.cast<float>();
        mt::FaceDetector faces;
        for (std::size_t i = 0; i < gen.frameCount(); i += std::size_t(o.every)) {
          const GeneratedFrame frame = gen.frame(i);
          ++f.frames;
          cv::Mat depth = mt::bilateralFilterDepth(mt::depthToMetres(frame.depth_mm));
          mt::cutBeyond(depth, 1.3f);
          const cv::Mat vertices = mt::vertexMap(depth, K), normals = mt::normalMap(vertices);
          const int head_px = cv::countNonZero((frame.label == 1) & (frame.depth_mm > 0));
          cv::Rect roi;
          if (o.face_roi)
            if (auto box = faces.detect(frame.rgb)) roi = *box;
          const double cpu0 = threadCpuMs();
          const auto estimate = estimator.estimate(vertices, normals, roi);
          const double cpu_ms = threadCpuMs() - cpu0;
          if (head_px == 0) {
            ++f.absent;
            if (estimate) ++f.false_answers;
            continue;
          }
          if (faceAngleToCamera(frame.camera_from_head) > 60) {
            ++f.turned_away;
            continue;
          }
          if (head_px < o.min_head_px) {
            ++f.out_of_view;
            continue;
          }
          ++f.evaluated;
          if (!estimate) {
            ++f.no_answer;
            ++f.failures;
            continue;
          }
          const Eigen::Matrix3d R = estimate->camera_from_model.linear().cast<double>();
          const double rot = Eigen::AngleAxisd(R.transpose() * frame.camera_from_head.linear()).angle() * 180 / M_PI;
          const double centre =
              1000 * (estimate->head_centre.cast<double>() - frame.camera_from_head * centre_model).norm();
          f.rot_deg.push_back(rot);
          f.centre_mm.push_back(centre);
          f.ms.push_back(estimate->ms);
          f.cpu_ms.push_back(cpu_ms);
          f.inlier_ratio.push_back(estimate->inlier_ratio);
          if (rot > 15 || centre > 20) {
            ++f.failures;
            char line[160];
            std::snprintf(line, sizeof(line), "%zu: %.1f deg, %.1f mm, inliers %.2f, support %.2f", i, rot, centre,
                          estimate->inlier_ratio, estimate->model_support);
            f.failed.push_back(line);
          }
        }
        std::printf(
            "bench_head_pose: %-8s %-6s evaluated %3d  success %5.1f %%  rot %5.2f deg  centre %5.2f mm  "
            "(p90 %5.2f deg %5.2f mm)  %5.1f ms (cpu %5.1f ms)  false answers %d/%d\n",
            head.c_str(), script.c_str(), f.evaluated,
            f.evaluated ? 100.0 * (1.0 - double(f.failures) / f.evaluated) : NAN, median(f.rot_deg),
            median(f.centre_mm), percentile(f.rot_deg, 0.9), percentile(f.centre_mm, 0.9), median(f.ms),
            median(f.cpu_ms), f.false_answers, f.absent);
        std::fflush(stdout);
        all.push_back(f);
      }
    }
    std::vector<double> rot, centre, ms, cpu_ms;
    int evaluated = 0, failures = 0, absent = 0, false_answers = 0;
    for (const Figures& f : all) {
      rot.insert(rot.end(), f.rot_deg.begin(), f.rot_deg.end());
      centre.insert(centre.end(), f.centre_mm.begin(), f.centre_mm.end());
      ms.insert(ms.end(), f.ms.begin(), f.ms.end());
      cpu_ms.insert(cpu_ms.end(), f.cpu_ms.begin(), f.cpu_ms.end());
      evaluated += f.evaluated, failures += f.failures, absent += f.absent, false_answers += f.false_answers;
    }
    const double success = evaluated ? 1.0 - double(failures) / evaluated : NAN;
    std::ofstream out(o.out);
    if (!out) throw std::runtime_error("cannot write " + o.out);
    out << "{\n  \"summary\": {\n    \"head_pose_rot_err_deg_median\": " << num(median(rot))
        << ",\n    \"head_pose_centre_err_mm_median\": " << num(median(centre))
        << ",\n    \"head_pose_success_ratio\": " << num(success)
        << ",\n    \"head_pose_ms_median\": " << num(median(ms)) << "\n  },\n  \"settings\": {\"every\": " << o.every
        << ", \"min_head_px\": " << o.min_head_px << ", \"face_roi\": " << (o.face_roi ? "true" : "false")
        << ", \"threads\": " << o.threads << ", \"model_error_mm\": " << o.model_error_mm
        << ", \"max_face_angle_deg\": 60, \"failure_rot_deg\": 15, \"failure_centre_mm\": 20}"
        << ",\n  \"head_pose_rot_err_deg_p90\": " << num(percentile(rot, 0.9))
        << ",\n  \"head_pose_centre_err_mm_p90\": " << num(percentile(centre, 0.9))
        << ",\n  \"head_pose_ms_max\": " << num(percentile(ms, 1.0))
        << ",\n  \"head_pose_cpu_ms_median\": " << num(median(cpu_ms))
        << ",\n  \"head_pose_cpu_ms_max\": " << num(percentile(cpu_ms, 1.0))
        << ",\n  \"evaluated_frames\": " << evaluated << ",\n  \"failures\": " << failures
        << ",\n  \"head_absent_frames\": " << absent << ",\n  \"false_answers_head_absent\": " << false_answers
        << ",\n  \"runs\": [";
    for (std::size_t i = 0; i < all.size(); ++i) out << (i ? ",\n    " : "\n    ") << json(all[i]);
    out << "\n  ]\n}\n";
    std::printf(
        "bench_head_pose: all: %d frames, success %.1f %%, rotation %.2f deg, centre %.2f mm (medians), "
        "%.1f ms median (cpu %.1f ms), %.1f ms max (cpu %.1f ms), %d false answers in %d frames without the head -> "
        "%s\n",
        evaluated, 100 * success, median(rot), median(centre), median(ms), median(cpu_ms), percentile(ms, 1.0),
        percentile(cpu_ms, 1.0), false_answers, absent, o.out.c_str());
  } catch (const std::exception& e) {
    std::cerr << "bench_head_pose: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
