// Per-sample lighting kernels: the SH light's diffuse irradiance (its clamped quadratic, or
// the octahedral table) and Blinn-Phong shading with the dominant light.
#pragma once

#include "frame.hpp"

namespace marvis_render::ray_cast {

// Irradiance / pi at a unit normal from the light's clamped quadratic.
inline void diffuseQuadratic(const SceneLight& light, float x, float y, float z, float out[3]) {
  const Eigen::Vector4f* q = light.quadratic.data();
  const Eigen::Vector4f e = (q[0] + x * q[1] + y * q[2] + z * q[3] + (x * y) * q[4] + (y * z) * q[5] + (x * z) * q[6] +
                             (x * x) * q[7] + (y * y) * q[8])
                                .cwiseMax(0.0f);
  out[0] = e[0];
  out[1] = e[1];
  out[2] = e[2];
}

// Irradiance / pi at a unit normal: the quadratic, else bilinear lookup in the octahedral table.
inline void diffuseLookup(const SceneLight& light, float nx, float ny, float nz, float out[3]) {
  if (!light.quadratic.empty()) {
    diffuseQuadratic(light, nx, ny, nz, out);
    return;
  }
  constexpr int kSize = SceneLight::kMapSize;
  const float inv_l1 = 1.0f / (std::abs(nx) + std::abs(ny) + std::abs(nz));
  float x = nx * inv_l1, y = ny * inv_l1;
  if (nz < 0) {  // lower hemisphere: folded over the diagonals
    const float ox = x;
    x = (1 - std::abs(y)) * (ox >= 0 ? 1.0f : -1.0f);
    y = (1 - std::abs(ox)) * (y >= 0 ? 1.0f : -1.0f);
  }
  const float fx = std::clamp((x * 0.5f + 0.5f) * kSize - 0.5f, 0.0f, kSize - 1.0f);
  const float fy = std::clamp((y * 0.5f + 0.5f) * kSize - 0.5f, 0.0f, kSize - 1.0f);
  const int x0 = std::min(int(fx), kSize - 2), y0 = std::min(int(fy), kSize - 2);
  const float wx = fx - x0, wy = fy - y0;
  const float* p = light.irradiance[0].data() + 3 * (y0 * kSize + x0);
  const float* q = p + 3 * kSize;
  for (int c = 0; c < 3; ++c) {
    const float a = p[c] + wx * (p[3 + c] - p[c]), b = q[c] + wx * (q[3 + c] - q[c]);
    out[c] = a + wy * (b - a);
  }
}

// Blinn-Phong with the scene light: associated colour rgb (alpha `alpha`) lit at the normal
// of an index-space gradient.
inline void shade(const RayCastScene& s, const FrameSetup& f, const Ray& r, Vec3 g, float alpha, float rgb[3],
                  float* shading_intensity) {
  const Eigen::Matrix3f& m = f.camera_from_gradient;
  // Values rise into tissue, so the outward normal is minus the gradient; two-sided.
  float nx = -(m(0, 0) * g.x + m(0, 1) * g.y + m(0, 2) * g.z);
  float ny = -(m(1, 0) * g.x + m(1, 1) * g.y + m(1, 2) * g.z);
  float nz = -(m(2, 0) * g.x + m(2, 1) * g.y + m(2, 2) * g.z);
  const float len2 = nx * nx + ny * ny + nz * nz;
  if (len2 > 1e-24f) {
    const float inv = 1.0f / std::sqrt(len2);
    nx *= inv;
    ny *= inv;
    nz *= inv;
  } else {
    nx = r.to_eye.x;
    ny = r.to_eye.y;
    nz = r.to_eye.z;
  }
  if (nx * r.to_eye.x + ny * r.to_eye.y + nz * r.to_eye.z < 0) {
    nx = -nx;
    ny = -ny;
    nz = -nz;
  }
  const Material& mat = f.options.material;
  float diffuse[3];
  diffuseLookup(s.light, nx, ny, nz, diffuse);
  const float nh = std::max(0.0f, nx * r.half.x + ny * r.half.y + nz * r.half.z);
  const float spec = alpha * mat.specular * f.specularAt(nh);
  for (int c = 0; c < 3; ++c)
    rgb[c] = rgb[c] * (mat.ambient + mat.diffuse * diffuse[c]) + spec * s.light.dominant_colour[c];
  if (shading_intensity) *shading_intensity = std::clamp((diffuse[0] + diffuse[1] + diffuse[2]) / 3.0f, 0.0f, 1.0f);
}

}  // namespace marvis_render::ray_cast
