// Spherical-harmonics lighting from a photographed light probe (a mirror ball seen by a
// webcam): pixel-to-direction mappings with exact solid angles, precomputed basis x
// solid-angle tables per crop size w, linearisation of 8-bit images, the projection itself,
// and the dominant light (Eq. 5.9-5.10 of the seed).
//
// Which mapping is right: a mirror ball photographed from afar reflects the direction
// r = v - 2 (v.n) n, i.e. the angle from the view direction is 2 asin(rho) at normalised
// radius rho, and every pixel of the disc covers the same solid angle, d_omega = 4 dA
// (dA in units of the ball's radius): the whole disc is 4 pi. The seed's Eq. 5.6
// (phi = pi rho) is the *angular map* of Debevec's light-probe gallery, whose exact solid
// angle is d_omega = pi^2 sinc(rho) dA = (2 pi / w)^2 sinc(rho) per pixel — the seed's
// formula, exact for angular maps but wrong for a mirror-ball photograph.
#pragma once

#include "marvis_lighting/spherical_harmonics.hpp"

#include <opencv2/core.hpp>

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace marvis_lighting {

enum class ProbeMapping { kMirrorBall, kAngularMap };

// Direction (probe camera's optical frame: x right, y down, z forward) seen at normalised
// crop coordinates (a, b) in [-1, 1]^2, for a unit-disc probe image; false outside the disc.
bool probeDirection(ProbeMapping mapping, double a, double b, Eigen::Vector3d& dir);

// The inverse: normalised crop coordinates (a, b) at which a unit direction is seen.
void probeCoordinates(ProbeMapping mapping, const Eigen::Vector3d& dir, double& a, double& b);

// Exact solid angle of crop pixel (x, y) of a w x w crop (integrated over the pixel's part
// inside the disc), and the seed's approximation (2 pi / w)^2 sinc(rho) at its centre.
double pixelSolidAngle(ProbeMapping mapping, int w, int x, int y);
double seedSincSolidAngle(int w, int x, int y);

// Basis x solid angle for every pixel of a w x w crop: estimation is then 9 multiply-adds
// per pixel and channel. Plain arrays so that other back ends can reuse the table.
// A rim pixel mixes the ball with the wall behind it; the wall's radiance, read from the
// crop's corners, is taken out: ball = (value - (1 - coverage) wall) / coverage.
struct ProbeTable {
  int w = 0;
  ProbeMapping mapping = ProbeMapping::kMirrorBall;
  std::vector<int> pixels;                          // crop pixel index y * w + x, inside the disc
  std::vector<std::array<float, kShCount>> weight;  // Y_i(omega) d_omega / coverage per listed pixel
  std::vector<float> coverage;                      // share of each listed pixel on the ball
  std::vector<int> background;                      // crop pixels clear of the ball (its corners)
  std::array<float, kShCount> background_weight{};  // sum of weight * (1 - coverage)
};
ProbeTable makeProbeTable(int w, ProbeMapping mapping = ProbeMapping::kMirrorBall);
// Fills `background` and `background_weight` of a table whose pixels, weights and coverage
// are set (pixels at least 3 crop pixels and 6 % of the radius outside the disc).
void addBackground(ProbeTable& table);

// 8-bit value -> linear radiance, one table for every channel (inverse gamma here; a
// recovered camera response: ResponseCurve in hdr_bracket.hpp).
struct Linearisation {
  std::array<float, 256> table{};
  static Linearisation inverseGamma(double gamma = 2.2);
};

// SH of the radiance in a w x w RGB8 crop of the probe (the ball's bounding square), in the
// probe camera's optical frame. The crop must be CV_8UC3 of size w x w.
ShCoefficients estimateSh(const cv::Mat& crop_rgb, const ProbeTable& table, const Linearisation& lin);

// The same from a linear float crop (CV_32FC3), e.g. an HDR probe.
ShCoefficients estimateShLinear(const cv::Mat& crop_linear, const ProbeTable& table);

// Dominant light (Eq. 5.9-5.10): direction from the band-1 coefficients of the grey SH,
// colour L_c = sum_i c L_d[i] f_i / sum_i (c L_d[i])^2 with c = 1.44395, per channel.
struct DominantLight {
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit, towards the light
  Eigen::Vector3d colour = Eigen::Vector3d::Zero();      // linear RGB
};
DominantLight dominantLight(const ShCoefficients& sh);

// Diffuse (SH irradiance) plus Blinn-Phong specular from the dominant light, for the
// renderer: radiance leaving a surface with albedo, normal n and unit direction to the eye.
Eigen::Vector3d shade(const ShCoefficients& sh, const DominantLight& light, const Eigen::Vector3d& albedo,
                      const Eigen::Vector3d& normal, const Eigen::Vector3d& to_eye, double specular = 0.3,
                      double shininess = 32.0);

// Average relative accuracy of the 9 coefficients (the seed's ARA), grey level:
// mean over i of 1 - |e_i - t_i| / |t_i|.
double averageRelativeAccuracy(const ShCoefficients& estimate, const ShCoefficients& truth);

// Grey (luminance) coefficients of RGB ones.
std::array<double, kShCount> greySh(const ShCoefficients& sh);

}  // namespace marvis_lighting
