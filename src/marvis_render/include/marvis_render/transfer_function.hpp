// Transfer functions: piecewise-linear colour and opacity over the volume's values, read from
// a small text file (presets in marvis_render/transfer_functions/*.tf), and the lookup tables
// the ray caster uses (opacity-corrected, associated colours; the pre-integrated 2-D table).
//
// File format, one item per line, '#' starts a comment:
//   name ct_skin
//   units absolute            # or "relative": values are fractions of the volume's [min, max]
//   iso 500                   # suggested iso-value for iso-surface mode (optional)
//   point VALUE R G B OPACITY # control point; R G B in [0, 1]; OPACITY in [0, 1] per unit_distance
//   unit_distance 1.0         # mm over which OPACITY applies (as VTK's ScalarOpacityUnitDistance)
// Points are sorted by value; below the first / above the last the end points hold.
#pragma once

#include <algorithm>

#include <Eigen/Core>

#include <stdexcept>
#include <string>
#include <vector>

namespace marvis_render {

class TransferFunctionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct TfPoint {
  double value = 0;
  Eigen::Vector3f rgb = Eigen::Vector3f::Zero();
  float opacity = 0;
};

struct TransferFunction {
  std::string name;
  bool relative = false;  // values are fractions of the volume's range
  double iso = 0;         // suggested iso-value (in the file's units)
  bool has_iso = false;
  double unit_distance_mm = 1.0;
  std::vector<TfPoint> points;  // sorted by value, at least one

  // Colour and opacity at a value (in the units of the points).
  Eigen::Vector4f evaluate(double value) const;
  // The same function with values in the volume's units.
  TransferFunction absolute(float volume_min, float volume_max) const;
};

// Throws TransferFunctionError naming the file (and line) on any problem.
TransferFunction readTransferFunction(const std::string& path);
TransferFunction parseTransferFunction(const std::string& text, const std::string& source = "<text>");
std::string formatTransferFunction(const TransferFunction& tf);
// The presets folder a tool uses by default: `source_dir` (the package's transfer_functions/,
// compiled in) while it exists, else the installed one beside the running program
// (<prefix>/lib/marvis_render/<tool> -> <prefix>/share/marvis_render/transfer_functions).
std::string defaultPresetsDir(const std::string& source_dir);

// Lookup tables for one step length. Entries are associated (premultiplied) colours and the
// opacity of one step: alpha = 1 - (1 - opacity)^(step / unit_distance).
struct TfTables {
  float domain_min = 0, domain_max = 1;  // the values the table covers
  float scale = 0;                       // (entries - 1) / (domain_max - domain_min)
  std::vector<Eigen::Vector4f> step;     // 1-D table, `entries` long
  std::vector<Eigen::Vector4f> raw;      // the TF itself (straight colour, opacity), for MIP
  std::vector<float> opacity_prefix;     // prefix count of entries with non-zero opacity
  int preint_size = 0;                   // pre-integrated table is preint_size^2 (front, back)
  std::vector<Eigen::Vector4f> preint;   // row = front sample, column = back sample
  float preint_scale = 0;

  float index(float value) const {  // continuous table index, clamped
    return std::clamp((value - domain_min) * scale, 0.0f, float(step.size() - 1));
  }
  // Whether any value in [lo, hi] has non-zero opacity; inline, the ray caster asks per sample.
  bool anyVisible(float lo, float hi) const {
    const int a = int(index(lo));  // index >= 0: truncation is floor
    const int b = std::min(int(index(hi)) + 1, int(step.size()) - 1);
    return opacity_prefix[b + 1] - opacity_prefix[a] > 0;
  }
};

// The 1-D table (entries values over [domain_min, domain_max], the TF's own range extended
// to the volume's) and, when preint_size > 0, the pre-integrated table for the same step:
// for a segment whose value runs linearly from s_f to s_b, the exact front-to-back integral
// of colour and extinction, computed numerically with `substeps` sub-samples per segment.
TfTables buildTfTables(const TransferFunction& absolute_tf, float domain_min, float domain_max, double step_mm,
                       int entries = 4096, int preint_size = 0, int substeps = 64);

// Pre-integrated colour and opacity of one segment [s_f, s_b] of length step_mm, by the
// same numerical front-to-back integral (reference for the table and for tests).
Eigen::Vector4f preintegrateSegment(const TransferFunction& absolute_tf, double s_front, double s_back, double step_mm,
                                    int substeps);

}  // namespace marvis_render
