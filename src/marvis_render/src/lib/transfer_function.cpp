#include "marvis_render/transfer_function.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace marvis_render {
namespace {

[[noreturn]] void fail(const std::string& source, int line, const std::string& what) {
  std::ostringstream s;
  s << source;
  if (line > 0) s << ":" << line;
  s << ": " << what;
  throw TransferFunctionError(s.str());
}

// Extinction per mm of an opacity given per unit distance.
double extinction(float opacity, double unit_distance_mm) {
  const double a = std::min(double(opacity), 1.0 - 1e-6);
  return -std::log1p(-a) / unit_distance_mm;
}

}  // namespace

Eigen::Vector4f TransferFunction::evaluate(double value) const {
  auto rgba = [](const TfPoint& p) { return Eigen::Vector4f(p.rgb.x(), p.rgb.y(), p.rgb.z(), p.opacity); };
  if (points.empty()) return Eigen::Vector4f::Zero();
  if (value <= points.front().value) return rgba(points.front());
  if (value >= points.back().value) return rgba(points.back());
  const auto hi =
      std::upper_bound(points.begin(), points.end(), value, [](double v, const TfPoint& p) { return v < p.value; });
  const auto lo = hi - 1;
  const double w = (value - lo->value) / std::max(hi->value - lo->value, 1e-12);
  return rgba(*lo) * float(1 - w) + rgba(*hi) * float(w);
}

TransferFunction TransferFunction::absolute(float volume_min, float volume_max) const {
  TransferFunction tf = *this;
  if (!relative) return tf;
  const double range = double(volume_max) - volume_min;
  for (TfPoint& p : tf.points) p.value = volume_min + p.value * range;
  tf.iso = volume_min + iso * range;
  tf.relative = false;
  return tf;
}

TransferFunction parseTransferFunction(const std::string& text, const std::string& source) {
  TransferFunction tf;
  std::istringstream in(text);
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    line = line.substr(0, line.find('#'));
    std::istringstream words(line);
    std::string key;
    if (!(words >> key)) continue;
    auto need = [&](bool ok, const char* what) {
      if (!ok) fail(source, number, what);
    };
    if (key == "name") {
      need(bool(words >> tf.name), "name needs a word");
    } else if (key == "units") {
      std::string u;
      need(bool(words >> u) && (u == "absolute" || u == "relative"), "units must be absolute or relative");
      tf.relative = u == "relative";
    } else if (key == "iso") {
      need(bool(words >> tf.iso) && std::isfinite(tf.iso), "iso needs a number");
      tf.has_iso = true;
    } else if (key == "unit_distance") {
      need(bool(words >> tf.unit_distance_mm) && tf.unit_distance_mm > 0, "unit_distance must be > 0 (mm)");
    } else if (key == "point") {
      TfPoint p;
      need(bool(words >> p.value >> p.rgb.x() >> p.rgb.y() >> p.rgb.z() >> p.opacity),
           "point needs VALUE R G B OPACITY");
      need(std::isfinite(p.value), "point value must be finite");
      need(p.rgb.minCoeff() >= 0 && p.rgb.maxCoeff() <= 1 && p.opacity >= 0 && p.opacity <= 1,
           "colour and opacity must lie in [0, 1]");
      tf.points.push_back(p);
    } else {
      fail(source, number, "unknown key '" + key + "'");
    }
    std::string extra;
    need(!(words >> extra), "extra words at the end of the line");
  }
  if (tf.points.empty()) fail(source, 0, "no 'point' lines");
  std::stable_sort(tf.points.begin(), tf.points.end(),
                   [](const TfPoint& a, const TfPoint& b) { return a.value < b.value; });
  if (tf.name.empty()) tf.name = source;
  return tf;
}

TransferFunction readTransferFunction(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw TransferFunctionError(path + ": cannot open");
  std::stringstream text;
  text << in.rdbuf();
  return parseTransferFunction(text.str(), path);
}

std::string formatTransferFunction(const TransferFunction& tf) {
  std::ostringstream s;
  s << "name " << tf.name << "\nunits " << (tf.relative ? "relative" : "absolute") << "\n";
  if (tf.has_iso) s << "iso " << tf.iso << "\n";
  s << "unit_distance " << tf.unit_distance_mm << "\n";
  for (const TfPoint& p : tf.points)
    s << "point " << p.value << " " << p.rgb.x() << " " << p.rgb.y() << " " << p.rgb.z() << " " << p.opacity << "\n";
  return s.str();
}

Eigen::Vector4f preintegrateSegment(const TransferFunction& tf, double s_front, double s_back, double step_mm,
                                    int substeps) {
  // Midpoint rule over substeps, front to back: each piece has constant colour and extinction.
  Eigen::Vector4f acc = Eigen::Vector4f::Zero();
  const double dx = step_mm / substeps;
  for (int i = 0; i < substeps; ++i) {
    const double s = s_front + (s_back - s_front) * (i + 0.5) / substeps;
    const Eigen::Vector4f c = tf.evaluate(s);
    const float alpha = float(-std::expm1(-extinction(c.w(), tf.unit_distance_mm) * dx));
    acc.head<3>() += (1 - acc.w()) * alpha * c.head<3>();
    acc.w() += (1 - acc.w()) * alpha;
  }
  return acc;
}

TfTables buildTfTables(const TransferFunction& tf, float domain_min, float domain_max, double step_mm, int entries,
                       int preint_size, int substeps) {
  TfTables t;
  t.domain_min = std::min<float>(domain_min, float(tf.points.front().value));
  t.domain_max = std::max<float>(domain_max, float(tf.points.back().value));
  if (!(t.domain_max > t.domain_min)) t.domain_max = t.domain_min + 1;
  entries = std::max(entries, 2);
  t.scale = float(entries - 1) / (t.domain_max - t.domain_min);
  t.step.resize(entries);
  t.raw.resize(entries);
  t.opacity_prefix.assign(entries + 1, 0.0f);
  for (int i = 0; i < entries; ++i) {
    const double value = t.domain_min + i / double(t.scale);
    const Eigen::Vector4f c = tf.evaluate(value);
    const float alpha = float(-std::expm1(-extinction(c.w(), tf.unit_distance_mm) * step_mm));
    t.raw[i] = c;
    t.step[i] = Eigen::Vector4f(c.x() * alpha, c.y() * alpha, c.z() * alpha, alpha);
    t.opacity_prefix[i + 1] = t.opacity_prefix[i] + (c.w() > 0 ? 1.0f : 0.0f);
  }
  // A zero-opacity entry next to a non-zero one still interpolates to non-zero values
  // (the lookup rounds), so visibility widens by one entry each way.
  std::vector<float> widened(entries + 1, 0.0f);
  for (int i = 0; i < entries; ++i) {
    const bool vis = t.opacity_prefix[i + 1] > t.opacity_prefix[i] ||
                     (i > 0 && t.opacity_prefix[i] > t.opacity_prefix[i - 1]) ||
                     (i + 1 < entries && t.opacity_prefix[i + 2] > t.opacity_prefix[i + 1]);
    widened[i + 1] = widened[i] + (vis ? 1.0f : 0.0f);
  }
  t.opacity_prefix.swap(widened);
  if (preint_size > 1) {
    t.preint_size = preint_size;
    t.preint_scale = float(preint_size - 1) / (t.domain_max - t.domain_min);
    t.preint.resize(std::size_t(preint_size) * preint_size);
    for (int f = 0; f < preint_size; ++f)
      for (int b = 0; b < preint_size; ++b)
        t.preint[std::size_t(f) * preint_size + b] =
            preintegrateSegment(tf, t.domain_min + f / double(t.preint_scale),
                                t.domain_min + b / double(t.preint_scale), step_mm, substeps);
  }
  return t;
}

std::string defaultPresetsDir(const std::string& source_dir) {
  namespace fs = std::filesystem;
  std::error_code error;
  if (fs::is_directory(source_dir, error)) return source_dir;
  const fs::path program = fs::read_symlink("/proc/self/exe", error);
  if (error) return source_dir;
  const fs::path installed =
      program.parent_path().parent_path().parent_path() / "share" / "marvis_render" / "transfer_functions";
  return fs::is_directory(installed, error) ? installed.string() : source_dir;
}

}  // namespace marvis_render
