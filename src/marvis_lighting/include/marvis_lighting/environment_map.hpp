// A real HDR environment as a latitude-longitude map of linear RGB radiance, in a frame
// with z up (the `world` frame of the recordings). Column u (0..1, left to right) has
// azimuth phi = pi (1 - 2u), so the map's centre looks along +x and its right half
// towards -y; row v (0..1, top to bottom) has polar angle theta = pi v from +z.
// Direction d = (sin(theta) cos(phi), sin(theta) sin(phi), cos(theta)).
#pragma once

#include "marvis_lighting/spherical_harmonics.hpp"

#include <opencv2/core.hpp>

#include <cstddef>
#include <string>

namespace marvis_lighting {

struct EnvironmentMap {
  cv::Mat radiance;  // CV_32FC3, RGB order, linear

  // Bilinear lookup of the radiance arriving from a unit direction (wraps in azimuth).
  Eigen::Vector3d sample(const Eigen::Vector3d& dir) const;
  // Mean luminance over the sphere (solid-angle weighted).
  double meanLuminance() const;
};

// Largest environment map accepted, in pixels (8192 x 4096).
constexpr std::size_t kMaxEnvironmentPixels = std::size_t(1) << 25;

// Loads a Radiance .hdr as a lat-long map; throws std::runtime_error naming the file when it
// is missing, not a Radiance file, larger than kMaxEnvironmentPixels (refused from its header,
// before anything is allocated), not 2:1, or holds radiance that is not finite.
EnvironmentMap loadEnvironmentMap(const std::string& path);

Eigen::Vector3d latLongDirection(double u, double v);
void latLongCoordinates(const Eigen::Vector3d& dir, double& u, double& v);

// Exact SH projection of the map taken as piecewise constant over its pixels: the basis
// functions are integrated in closed form over each pixel's patch of the sphere.
ShCoefficients projectToSh(const EnvironmentMap& env);

}  // namespace marvis_lighting
