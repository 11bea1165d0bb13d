// The per-frame constants of every ray (camera, volume placement, clip box and planes, the
// ray-start bounds) and the state of one ray: what the marches and the dispatch share.
#pragma once

#include "sampling_shared.hpp"

#include <opencv2/core.hpp>

namespace marvis_render::ray_cast {

// The per-frame constants of every ray.
struct FrameSetup {
  PinholeCamera camera;
  Eigen::Matrix3f index_from_camera;     // padded index units per mm along a camera direction
  Vec3 camera_in_index{0, 0, 0};         // the eye, padded index coordinates
  Eigen::Matrix3f camera_from_gradient;  // index-space gradient -> camera-frame direction
  float box_lo[3], box_hi[3];            // volume box (padded)
  float clip_lo[3], clip_hi[3];          // kept box (padded)
  std::vector<Eigen::Vector4f> planes;   // kept half-spaces in padded index coordinates
  bool clipped = false;
  float diagonal_mm = 1;  // for the context-preserving eye distance
  RenderOptions options;
  // Per pixel of `start_rect`, a lower bound of the depth (camera z, mm) where the ray can
  // first meet a visible sample, infinity where it cannot; null when not computed (clipping,
  // the eye among the visible blocks, MIP).
  const float* ray_start = nullptr;
  cv::Rect start_rect;
  float cx = 0, cy = 0, inv_fx = 1, inv_fy = 1;  // the camera's, for ray directions
  bool needs_half = true;                        // Blinn's half vector per ray (shaded modes)
  static constexpr int kSpecularEntries = 512;
  float specular[kSpecularEntries + 1];  // (n . h)^shininess, tabulated: pow() per sample is slow
  float specularAt(float nh) const {
    const float x = std::min(nh, 1.0f) * kSpecularEntries;
    const int i = std::min(int(x), kSpecularEntries - 1);
    return specular[i] + (x - i) * (specular[i + 1] - specular[i]);
  }
};

struct Ray {
  Vec3 o, d;        // padded index position at t = 0 and per mm of t
  float inv_d[3];   // 1 / d per axis (huge where d is 0)
  int positive[3];  // d > 0 per axis
  float inv_max_d;  // mm of t per index unit along the ray's dominant axis
  Vec3 to_eye;      // camera frame, unit
  Vec3 half;        // Blinn's half vector of the dominant light and the eye, camera frame
  float dir_z = 1;  // camera z per mm of t (for depth)
};

// The ray's samples: sample n at parameter t0 + (n + jitter) step, its position one
// multiply-add from n (DVR 8 %, lit DVR 5 % faster than position = o + t d through t).
struct SampleGrid {
  Vec3 first, stride;  // padded index position of sample 0, and per sample
  float t_first, step;
  SampleGrid(const Ray& r, float t0, float jitter, float step_mm)
      : first(r.o + (t0 + jitter * step_mm) * r.d),
        stride(step_mm * r.d),
        t_first(t0 + jitter * step_mm),
        step(step_mm) {}
  float param(long n) const { return t_first + float(n) * step; }
  Vec3 position(long n) const {
    const float k = float(n);
    return {first.x + k * stride.x, first.y + k * stride.y, first.z + k * stride.z};
  }
};

struct PixelOut {
  float rgba[4] = {0, 0, 0, 0};
  float depth = std::numeric_limits<float>::quiet_NaN();
};

}  // namespace marvis_render::ray_cast
