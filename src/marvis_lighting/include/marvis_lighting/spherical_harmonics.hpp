// Real spherical harmonics of bands 0..2 (9 functions) and Ramamoorthi-Hanrahan diffuse
// irradiance. Basis order (l, m): (0,0) (1,-1) (1,0) (1,1) (2,-2) (2,-1) (2,0) (2,1) (2,2).
#pragma once

#include <Eigen/Core>

#include <array>
#include <cmath>

namespace marvis_lighting {

constexpr int kShCount = 9;

// Normalisation constants (the seed's 0.282095, 0.488603, 1.092548, 0.315392, 0.546274 are
// these rounded); exact values keep each band closed under rotation.
const double kSh0 = 0.5 / std::sqrt(M_PI);             // Y00
const double kSh1 = std::sqrt(3.0 / (4.0 * M_PI));     // Y1m
const double kSh2 = std::sqrt(15.0 / (4.0 * M_PI));    // Y2-2, Y2-1, Y21
const double kSh20 = std::sqrt(5.0 / (16.0 * M_PI));   // Y20
const double kSh22 = std::sqrt(15.0 / (16.0 * M_PI));  // Y22

// 9 coefficients of linear RGB radiance.
struct ShCoefficients {
  std::array<Eigen::Vector3d, kShCount> rgb{};
  ShCoefficients() { rgb.fill(Eigen::Vector3d::Zero()); }
};

// The 9 basis functions at a unit direction (x, y, z).
std::array<double, kShCount> shBasis(const Eigen::Vector3d& dir);

// Irradiance E(n) (Eq. 5.8, Ramamoorthi & Hanrahan 2001) for a unit normal; a Lambertian
// surface of albedo a then reflects radiance a * E / pi.
Eigen::Vector3d irradiance(const ShCoefficients& sh, const Eigen::Vector3d& normal);

// Coefficients expressed in another frame: sh_b(d) = sh_a(R_a_b d), where R_a_b rotates
// frame-b vectors into frame a. Exact (band-wise), computed by re-projection.
ShCoefficients rotated(const ShCoefficients& sh, const Eigen::Matrix3d& R_a_b);

}  // namespace marvis_lighting
