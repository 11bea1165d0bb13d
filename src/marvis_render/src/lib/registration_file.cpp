#include "marvis_render/registration_file.hpp"

#include "marvis_msgs/atomic_file.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace marvis_render {

ModelFingerprint ModelFingerprint::of(const OrientedPoints& model) {
  ModelFingerprint f;
  f.points = model.size();
  for (const auto& p : model.points) f.centroid += p.cast<double>();
  if (f.points > 0) f.centroid /= double(f.points);
  return f;
}

bool ModelFingerprint::matches(const ModelFingerprint& o, double tolerance) const {
  return points == o.points && (centroid - o.centroid).norm() <= tolerance;
}

namespace {

std::string list(const double* v, int n) {
  std::ostringstream s;
  s.precision(17);
  for (int i = 0; i < n; ++i) s << (i ? " " : "") << v[i];
  return s.str();
}

std::vector<double> numbers(const std::string& text, std::size_t count, const std::string& where) {
  std::istringstream in(text);
  std::vector<double> v;
  for (double x; in >> x;) v.push_back(x);
  if (v.size() != count || !in.eof())
    throw std::runtime_error(where + ": expected " + std::to_string(count) + " numbers, found '" + text + "'");
  for (double x : v)
    if (!std::isfinite(x)) throw std::runtime_error(where + ": a number is not finite");
  return v;
}

}  // namespace

void saveRegistration(const std::string& path, const SavedRegistration& s) {
  const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> R = s.placement.rotation;
  std::ostringstream out;
  out << "# MARVIS registration: the medical volume's physical frame (LPS, metres) in the reference\n"
      << "# model's frame, patient_head_from_volume = [rotation diag(scale) | translation].\n"
      << "rotation: " << list(R.data(), 9) << "\n"
      << "scale: " << list(s.placement.scale.data(), 3) << "\n"
      << "translation: " << list(s.placement.translation.data(), 3) << "\n"
      << "source: " << s.source << "\n"
      << "rms_mm: " << s.rms_mm << "\n"
      << "inlier_ratio: " << s.inlier_ratio << "\n"
      << "model_points: " << s.model.points << "\n"
      << "model_centroid: " << list(s.model.centroid.data(), 3) << "\n"
      << "volume: " << s.volume << "\n";
  marvis_msgs::writeFileAtomically(path, "registration file", [&](std::ostream& f) { f << out.str(); });
}

SavedRegistration loadRegistration(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("cannot open " + path);
  std::map<std::string, std::string> kv;
  std::string line;
  for (int n = 1; std::getline(f, line); ++n) {
    if (line.empty() || line[0] == '#') continue;
    const auto colon = line.find(':');
    if (colon == std::string::npos)
      throw std::runtime_error(path + ":" + std::to_string(n) + ": expected 'key: value'");
    std::string value = line.substr(colon + 1);
    value.erase(0, value.find_first_not_of(' '));
    kv[line.substr(0, colon)] = value;
  }
  for (const char* key : {"rotation", "scale", "translation", "model_points", "model_centroid"})
    if (!kv.count(key)) throw std::runtime_error(path + ": no '" + key + "' line");
  SavedRegistration s;
  const auto r = numbers(kv["rotation"], 9, path + ": rotation");
  const auto sc = numbers(kv["scale"], 3, path + ": scale");
  const auto t = numbers(kv["translation"], 3, path + ": translation");
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m(i, j) = r[3 * i + j] * sc[j];
    m(i, 3) = t[i];
  }
  try {
    s.placement = Placement::fromMatrix(m, 1e-6);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  s.source = kv.count("source") ? kv["source"] : "automatic";
  if (kv.count("rms_mm")) s.rms_mm = numbers(kv["rms_mm"], 1, path + ": rms_mm")[0];
  if (kv.count("inlier_ratio")) s.inlier_ratio = numbers(kv["inlier_ratio"], 1, path + ": inlier_ratio")[0];
  const double points = numbers(kv["model_points"], 1, path + ": model_points")[0];
  if (points < 0 || points != std::floor(points)) throw std::runtime_error(path + ": model_points is not a count");
  s.model.points = std::size_t(points);
  const auto c = numbers(kv["model_centroid"], 3, path + ": model_centroid");
  s.model.centroid = Eigen::Vector3d(c[0], c[1], c[2]);
  s.volume = kv.count("volume") ? kv["volume"] : "";
  return s;
}

}  // namespace marvis_render
