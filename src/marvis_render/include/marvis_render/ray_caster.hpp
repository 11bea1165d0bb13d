// CPU volume ray caster (the dissertation's chapter 4): single-pass, front-to-back, associated colours,
// pinhole camera with a sensor's intrinsics, the volume placed by a rigid transform. Modes:
// DVR, MIP, iso-surface (first hit, refined, Blinn-Phong), DVR with a pre-integrated transfer
// function, DVR with local illumination, context-preserving volume rendering (Bruckner
// 2005). Options: tri-cubic B-spline filtering (8 trilinear fetches, Sigg & Hadwiger 2005),
// stochastic jittering, empty-space skipping (8^3 min/max blocks against the transfer
// function), early ray termination, adaptive sampling, an axis-aligned clipping box and
// arbitrary clipping planes, and the occlusion of the clipped interior (Algorithm 5).
//
// The per-ray kernels are plain functions over plain structs (RayCastScene) so that a CUDA
// back end can reuse them; the CPU front end runs them over 32x32 tiles on OpenMP threads.
// Its parts, in src/lib/ray_caster/ (as InfiniTAM's visualisation engine): scene.hpp (the
// scene), *_shared.hpp (per-sample, lighting and per-ray kernels), scene_setup.cpp and
// visibility.cpp (the scene built per volume, per transfer function or mode), lighting.cpp
// (SceneLight), render_cpu.cpp (tiling and dispatch), output.cpp (blending, 8-bit RGBA).
#pragma once

#include "marvis_msgs/pinhole_camera.h"
#include "marvis_render/transfer_function.hpp"
#include "marvis_render/volume.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <cmath>
#include <memory>
#include <vector>

namespace marvis_render {

enum class RenderMode { Dvr, Mip, IsoSurface, ContextPreserving };

// Pinhole camera, pixel centres at integer coordinates (OpenCV's convention).
using marvis::PinholeCamera;  // the one camera model (marvis_msgs/pinhole_camera.h)

// Plane n . x + offset >= 0 is kept; x in the volume's physical frame (LPS, mm).
struct ClipPlane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitX();
  double offset = 0;
};

struct Material {
  float ambient = 0.3f, diffuse = 0.7f, specular = 0.3f, shininess = 32.0f;
};

struct RenderOptions {
  RenderMode mode = RenderMode::Dvr;
  bool pre_integrated = false;       // DVR / context-preserving: 2-D pre-integrated table
  bool lighting = false;             // DVR: Blinn-Phong local illumination
  bool central_differences = false;  // gradients by six extra fetches instead of the precomputed volume
  bool tricubic = false;             // fast tri-cubic B-spline filtering instead of trilinear
  bool jitter = false;               // stochastic jittering of the ray start
  std::uint32_t jitter_seed = 0;     // per frame, so that successive frames average out
  bool empty_space_skipping = true;
  bool early_termination = true;
  float termination_opacity = 0.99f;
  bool adaptive = false;          // longer steps through transparent samples (without empty-space
                                  // skipping, whose occupancy cells skip them exactly)
  float adaptive_max_factor = 4;  // the longest step, in base steps
  double step_mm = 1.0;           // sample distance along the ray
  float iso_value = 500;
  Eigen::Vector3f iso_colour{0.95f, 0.8f, 0.7f};
  float kappa_t = 1.5f, kappa_s = 0.6f;  // context-preserving parameters
  Material material;
  bool clip_box = false;  // keep [clip_min, clip_max] (fractions 0..1 of each index axis)
  Eigen::Vector3d clip_min = Eigen::Vector3d::Zero(), clip_max = Eigen::Vector3d::Ones();
  std::vector<ClipPlane> clip_planes;
  bool occlude_clipped_interior = false;  // Algorithm 5
  float depth_opacity = 0.5f;             // depth = where the accumulated opacity first reaches this
  int threads = 2;
};

// Light in the camera frame: diffuse irradiance over normals (octahedral table, so that any
// SH estimate or a plain directional light costs one lookup) and one dominant light for the
// specular term. Irradiance is stored divided by pi (radiance of a white Lambertian surface).
struct SceneLight {
  static constexpr int kMapSize = 32;
  std::vector<Eigen::Vector3f> irradiance;  // kMapSize^2
  // When the function is a clamped quadratic max(0, q(n)) -- any SH irradiance of order 2, a
  // directional light -- its 9 coefficient colours (1, x, y, z, xy, yz, xz, x^2, y^2; z^2 is
  // 1 - x^2 - y^2 on the sphere) give it exactly and cheaper than the table. Empty otherwise.
  std::vector<Eigen::Vector4f> quadratic;
  Eigen::Vector3f dominant_direction{0, 0, -1};  // unit, towards the light, camera frame
  Eigen::Vector3f dominant_colour{1, 1, 1};

  // A white light at the camera, slightly above it: n . l diffuse, no ambient (the material's).
  static SceneLight headlight();
  // From a function n -> E(n)/pi (e.g. the SH irradiance) and the dominant light.
  template <class IrradianceOverPi>
  static SceneLight fromFunction(IrradianceOverPi f, const Eigen::Vector3f& dir, const Eigen::Vector3f& colour);
  static Eigen::Vector3f octDecode(float u, float v);         // texel coordinates in [0, 1]^2 -> unit normal
  Eigen::Vector3f diffuseAt(const Eigen::Vector3f& n) const;  // the quadratic, else a bilinear lookup
  // Scales the diffuse part (table and quadratic) by s.
  void scaleDiffuse(float s);

 private:
  // Fits `quadratic` to f where f > 0 and keeps it when max(0, q(n)) reproduces f everywhere
  // on a dense set of directions.
  template <class IrradianceOverPi>
  void fitQuadratic(IrradianceOverPi f);
  bool acceptQuadratic(const std::vector<Eigen::Vector3f>& normals, const std::vector<Eigen::Vector3f>& values);
};

struct RenderResult {
  cv::Mat rgba;   // CV_32FC4, associated colour (premultiplied by alpha), alpha
  cv::Mat depth;  // CV_32FC1, camera z in metres of the first significant sample, NaN where none
};

// Everything a ray kernel reads: a padded float copy of the volume, its block ranges, the
// precomputed gradients, tables and the camera-to-index mapping. Built by RayCaster.
namespace ray_cast {
struct RayCastScene;
}

class RayCaster {
 public:
  // Copies the volume (padded, float) and precomputes the 8^3 block ranges and gradients.
  explicit RayCaster(const Volume& volume);
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  // The transfer function in the volume's units (TransferFunction::absolute); tables are
  // rebuilt lazily for each step length.
  void setTransferFunction(const TransferFunction& tf);
  void setLight(const SceneLight& light);

  // camera_from_volume maps the volume's physical frame (LPS, metres) into the camera's
  // optical frame (metres).
  void render(const PinholeCamera& camera, const Eigen::Isometry3d& camera_from_volume, const RenderOptions& options,
              RenderResult& out);

  const Volume& volume() const { return volume_; }
  float minValue() const { return min_value_; }
  float maxValue() const { return max_value_; }
  // Gradient of the trilinear interpolant by central differences at a continuous index
  // (per index unit), and the precomputed gradient there; for tests.
  Eigen::Vector3f centralDifferenceGradient(const Eigen::Vector3f& index) const;
  Eigen::Vector3f precomputedGradient(const Eigen::Vector3f& index) const;
  // The filtered value at a continuous index position.
  float sampleTrilinear(const Eigen::Vector3f& index) const;
  float sampleTricubic(const Eigen::Vector3f& index) const;

 private:
  void prepareTables(const RenderOptions& options);

  Volume volume_;  // geometry only (data released after the padded copy)
  float min_value_ = 0, max_value_ = 0;
  std::unique_ptr<ray_cast::RayCastScene> scene_;
  TransferFunction tf_;
  bool tf_set_ = false;
  double tables_step_ = -1;
  bool tables_preint_ = false;
  std::uint64_t tf_version_ = 0, tables_version_ = ~0ull;
  struct VisibilityKey {
    std::uint64_t tables = ~0ull;
    bool iso = false;
    float iso_value = 0;
    bool tricubic = false;  // which filter's taps the occupancy cells cover
    int reach = 0;          // voxels the per-voxel ranges reach beyond the taps (pre-integrated segments)
    bool operator==(const VisibilityKey& o) const {
      return tables == o.tables && iso == o.iso && iso_value == o.iso_value && tricubic == o.tricubic &&
             reach == o.reach;
    }
  };
  VisibilityKey visibility_key_;
};

// Alpha-blends an associated-colour RGBA render over an RGB8 image of the same size.
void blendOver(const cv::Mat& rgba_float, const cv::Mat& rgb8, cv::Mat& out_rgb8);
// CV_8UC4 with straight (non-associated) alpha, for publishing and PNGs.
cv::Mat toRgba8(const cv::Mat& rgba_float);

template <class IrradianceOverPi>
SceneLight SceneLight::fromFunction(IrradianceOverPi f, const Eigen::Vector3f& dir, const Eigen::Vector3f& colour) {
  SceneLight light;
  light.irradiance.resize(kMapSize * kMapSize);
  for (int y = 0; y < kMapSize; ++y)
    for (int x = 0; x < kMapSize; ++x)
      light.irradiance[y * kMapSize + x] = f(octDecode((x + 0.5f) / kMapSize, (y + 0.5f) / kMapSize));
  light.dominant_direction = dir.normalized();
  light.dominant_colour = colour;
  light.fitQuadratic(f);
  return light;
}

template <class IrradianceOverPi>
void SceneLight::fitQuadratic(IrradianceOverPi f) {
  constexpr int kSamples = 48;  // directions on a latitude-longitude grid, poles included
  std::vector<Eigen::Vector3f> normals, values;
  for (int i = 0; i <= kSamples / 2; ++i)
    for (int j = 0; j < kSamples; ++j) {
      const float theta = float(M_PI) * i / (kSamples / 2), phi = 2 * float(M_PI) * (j + 0.37f * i) / kSamples;
      const Eigen::Vector3f n(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
      normals.push_back(n);
      values.push_back(f(n));
    }
  if (!acceptQuadratic(normals, values)) quadratic.clear();
}

}  // namespace marvis_render
