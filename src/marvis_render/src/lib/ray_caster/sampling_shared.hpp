// Per-sample kernels of the ray caster, shared by every march: 3-vectors, trilinear and
// tri-cubic B-spline filtering, gradients, transfer-function table lookups. Plain inline
// functions over RayCastScene, no virtual calls, so that a CUDA back end can reuse them (as
// InfiniTAM's Shared/*_Shared.h kernels).
#pragma once

#include "scene.hpp"

#include <algorithm>
#include <cmath>

namespace marvis_render::ray_cast {

struct Vec3 {
  float x, y, z;
};
inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator*(float s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline float dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 normalized(Vec3 a) {
  const float n = std::sqrt(dot(a, a));
  return n > 0 ? (1.0f / n) * a : a;
}

// Trilinear interpolation at a padded position.
inline float trilinear(const RayCastScene& s, float x, float y, float z) {
  const int i = int(x), j = int(y), k = int(z);
  const float fx = x - i, fy = y - j, fz = z - k;
  const float* p = s.data.data() + k * s.sz + j * s.sy + i;
  const float c00 = p[0] + fx * (p[1] - p[0]);
  const float c10 = p[s.sy] + fx * (p[s.sy + 1] - p[s.sy]);
  const float c01 = p[s.sz] + fx * (p[s.sz + 1] - p[s.sz]);
  const float c11 = p[s.sz + s.sy] + fx * (p[s.sz + s.sy + 1] - p[s.sz + s.sy]);
  const float c0 = c00 + fy * (c10 - c00);
  const float c1 = c01 + fy * (c11 - c01);
  return c0 + fz * (c1 - c0);
}

// Whether a sample at a padded position can be visible (its voxel's bit).
inline bool sampleVisible(const RayCastScene& s, float x, float y, float z) {
  const std::size_t c = std::size_t(std::ptrdiff_t(int(z)) * s.sz + std::ptrdiff_t(int(y)) * s.sy + int(x));
  return (s.voxel_visible[c >> 6] >> (c & 63)) & 1u;
}

// Cubic B-spline as two linear fetches per axis (Sigg & Hadwiger 2005): positions h0, h1
// and the weight g0 of the first.
inline void bsplineFetches(float x, float& h0, float& h1, float& g0) {
  const float i = float(int(x)), f = x - i;  // x >= 0 (padded coordinates)
  const float f2 = f * f, f3 = f2 * f;
  const float w0 = (1 - 3 * f + 3 * f2 - f3) / 6, w1 = (4 - 6 * f2 + 3 * f3) / 6;
  const float w2 = (1 + 3 * f + 3 * f2 - 3 * f3) / 6, w3 = f3 / 6;
  g0 = w0 + w1;
  h0 = i - 1 + w1 / g0;
  h1 = i + 1 + w3 / (w2 + w3);
}

inline float tricubic(const RayCastScene& s, float x, float y, float z) {
  float hx0, hx1, gx, hy0, hy1, gy, hz0, hz1, gz;
  bsplineFetches(x, hx0, hx1, gx);
  bsplineFetches(y, hy0, hy1, gy);
  bsplineFetches(z, hz0, hz1, gz);
  const float a = gy * (gx * trilinear(s, hx0, hy0, hz0) + (1 - gx) * trilinear(s, hx1, hy0, hz0)) +
                  (1 - gy) * (gx * trilinear(s, hx0, hy1, hz0) + (1 - gx) * trilinear(s, hx1, hy1, hz0));
  const float b = gy * (gx * trilinear(s, hx0, hy0, hz1) + (1 - gx) * trilinear(s, hx1, hy0, hz1)) +
                  (1 - gy) * (gx * trilinear(s, hx0, hy1, hz1) + (1 - gx) * trilinear(s, hx1, hy1, hz1));
  return gz * a + (1 - gz) * b;
}

template <bool kTricubic>
inline float sampleAt(const RayCastScene& s, float x, float y, float z) {
  return kTricubic ? tricubic(s, x, y, z) : trilinear(s, x, y, z);
}

// Trilinear interpolation of value and precomputed gradient at a padded position: out[0]
// is the value (the same as trilinear()), out[1..3] the gradient per index unit.
inline void trilinearValueGradient(const RayCastScene& s, float x, float y, float z, float out[4]) {
  const int i = int(x), j = int(y), k = int(z);
  const float fx = x - i, fy = y - j, fz = z - k;
  const float* p = s.value_gradient[0].v + 4 * (k * s.sz + j * s.sy + i);
  const std::ptrdiff_t sy = 4 * s.sy, sz = 4 * s.sz;
#if defined(__SSE2__)
  const __m128 wx = _mm_set1_ps(fx), wy = _mm_set1_ps(fy), wz = _mm_set1_ps(fz);
  auto lerp = [](__m128 a, __m128 b, __m128 w) { return _mm_add_ps(a, _mm_mul_ps(w, _mm_sub_ps(b, a))); };
  const __m128 c00 = lerp(_mm_load_ps(p), _mm_load_ps(p + 4), wx);
  const __m128 c10 = lerp(_mm_load_ps(p + sy), _mm_load_ps(p + sy + 4), wx);
  const __m128 c01 = lerp(_mm_load_ps(p + sz), _mm_load_ps(p + sz + 4), wx);
  const __m128 c11 = lerp(_mm_load_ps(p + sz + sy), _mm_load_ps(p + sz + sy + 4), wx);
  _mm_storeu_ps(out, lerp(lerp(c00, c10, wy), lerp(c01, c11, wy), wz));
#else
  for (int a = 0; a < 4; ++a) {
    const float* q = p + a;
    const float c00 = q[0] + fx * (q[4] - q[0]), c10 = q[sy] + fx * (q[sy + 4] - q[sy]);
    const float c01 = q[sz] + fx * (q[sz + 4] - q[sz]), c11 = q[sz + sy] + fx * (q[sz + sy + 4] - q[sz + sy]);
    const float c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
    out[a] = c0 + fz * (c1 - c0);
  }
#endif
}

// Trilinear interpolation of the precomputed gradients.
inline Vec3 precomputedGradientAt(const RayCastScene& s, float x, float y, float z) {
  float vg[4];
  trilinearValueGradient(s, x, y, z, vg);
  return {vg[1], vg[2], vg[3]};
}

template <bool kTricubic>
inline Vec3 centralDifferenceAt(const RayCastScene& s, float x, float y, float z) {
  return {0.5f * (sampleAt<kTricubic>(s, x + 1, y, z) - sampleAt<kTricubic>(s, x - 1, y, z)),
          0.5f * (sampleAt<kTricubic>(s, x, y + 1, z) - sampleAt<kTricubic>(s, x, y - 1, z)),
          0.5f * (sampleAt<kTricubic>(s, x, y, z + 1) - sampleAt<kTricubic>(s, x, y, z - 1))};
}

inline int tableEntry(const TfTables& t, float value) {
  return std::clamp(int((value - t.domain_min) * t.scale + 0.5f), 0, int(t.step.size()) - 1);
}

inline const Eigen::Vector4f& tableLookup(const TfTables& t, float value) { return t.step[tableEntry(t, value)]; }

inline float preintIndex(const TfTables& t, float value) {
  return std::clamp((value - t.domain_min) * t.preint_scale, 0.0f, float(t.preint_size - 1));
}

// Bilinear lookup in the pre-integrated table.
inline Eigen::Vector4f preintLookup(const TfTables& t, float front, float back) {
  const float f = preintIndex(t, front), b = preintIndex(t, back);
  const int f0 = std::min(int(f), t.preint_size - 2), b0 = std::min(int(b), t.preint_size - 2);
  const float wf = f - f0, wb = b - b0;
  const Eigen::Vector4f* row = t.preint.data() + std::size_t(f0) * t.preint_size + b0;
  const Eigen::Vector4f* next = row + t.preint_size;
  return (1 - wf) * ((1 - wb) * row[0] + wb * row[1]) + wf * ((1 - wb) * next[0] + wb * next[1]);
}

}  // namespace marvis_render::ray_cast
