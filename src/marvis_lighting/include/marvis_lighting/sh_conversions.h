// The one conversion between marvis_msgs/SphericalHarmonics and the lighting library's types
// (as voxblox_ros's conversions.h does for its messages): nine RGB SH coefficients of the
// radiance and the dominant light, in the message's frame. ROS side: nodes include it, the
// library does not.
#pragma once

#include <marvis_msgs/SphericalHarmonics.h>

#include <cmath>
#include <stdexcept>

#include "marvis_lighting/light_probe.hpp"
#include "marvis_lighting/spherical_harmonics.hpp"

namespace marvis_lighting {

struct ShEstimate {
  ShCoefficients sh;
  DominantLight dominant;
};

inline marvis_msgs::SphericalHarmonics shToMsg(const ShCoefficients& sh, const DominantLight& light,
                                               const std_msgs::Header& header, bool stale = false) {
  marvis_msgs::SphericalHarmonics m;
  m.header = header;
  for (int i = 0; i < kShCount; ++i) {
    m.red[i] = float(sh.rgb[i].x());
    m.green[i] = float(sh.rgb[i].y());
    m.blue[i] = float(sh.rgb[i].z());
  }
  m.dominant_direction.x = light.direction.x();
  m.dominant_direction.y = light.direction.y();
  m.dominant_direction.z = light.direction.z();
  m.dominant_color.r = float(light.colour.x());
  m.dominant_color.g = float(light.colour.y());
  m.dominant_color.b = float(light.colour.z());
  m.dominant_color.a = 1.0f;
  m.stale = stale;
  return m;
}

// A message without a dominant direction (all zero) lights from the camera's +z; another
// direction is normalised. Throws std::invalid_argument on a value that is not finite (a
// renderer lit by it would draw NaN).
inline ShEstimate shFromMsg(const marvis_msgs::SphericalHarmonics& m) {
  ShEstimate e;
  for (int i = 0; i < kShCount; ++i) e.sh.rgb[i] = Eigen::Vector3d(m.red[i], m.green[i], m.blue[i]);
  e.dominant.direction = Eigen::Vector3d(m.dominant_direction.x, m.dominant_direction.y, m.dominant_direction.z);
  e.dominant.colour = Eigen::Vector3d(m.dominant_color.r, m.dominant_color.g, m.dominant_color.b);
  for (const Eigen::Vector3d& c : e.sh.rgb)
    if (!c.allFinite()) throw std::invalid_argument("SH message with a coefficient that is not finite");
  if (!e.dominant.direction.allFinite() || !e.dominant.colour.allFinite())
    throw std::invalid_argument("SH message with a dominant light that is not finite");
  const double norm = e.dominant.direction.norm();
  // Below 1e-150 the square in norm() underflows and normalising would not give a unit vector.
  e.dominant.direction =
      norm > 1e-150 && std::isfinite(norm) ? Eigen::Vector3d(e.dominant.direction / norm) : Eigen::Vector3d::UnitZ();
  return e;
}

}  // namespace marvis_lighting
