#include "marvis_render/ray_caster.hpp"

#include <algorithm>
#include <cstdlib>
#include <new>
#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <sys/mman.h>

namespace marvis_render {

// ---------------------------------------------------------------------------------------
// The scene every kernel reads. Positions inside kernels are *padded* index coordinates
// (index + kPad), so that they are never negative (truncation is floor) and every tap of the
// tri-cubic filter lies inside the replicated border.
constexpr int kPad = 3;  // tri-cubic taps of a central difference reach 3 voxels out
constexpr int kBlock = 8;
constexpr int kCellShift = 2;  // occupancy cells of 4^3 voxels, over the padded grid

// Allocator for the large volume copies: 2 MiB-aligned and advised onto transparent huge
// pages, because rays stepping across slices touch a new 4 KiB page at almost every sample
// and the TLB misses cost as much as the cache misses.
template <class T>
struct HugePageAllocator {
  using value_type = T;
  HugePageAllocator() = default;
  template <class U>
  HugePageAllocator(const HugePageAllocator<U>&) {}
  T* allocate(std::size_t n) {
    constexpr std::size_t kHuge = std::size_t(1) << 21;
    const std::size_t bytes = (n * sizeof(T) + kHuge - 1) / kHuge * kHuge;
    void* p = std::aligned_alloc(kHuge, bytes);
    if (!p) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
    madvise(p, bytes, MADV_HUGEPAGE);  // advice only: without huge pages it still works
#endif
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t) { std::free(p); }
  template <class U>
  bool operator==(const HugePageAllocator<U>&) const { return true; }
  template <class U>
  bool operator!=(const HugePageAllocator<U>&) const { return false; }
};
template <class T>
using HugeVector = std::vector<T, HugePageAllocator<T>>;

// A voxel's value and its central differences (per index unit) side by side, so that a lit
// sample reads its value and gradient from the same cache lines, four lanes at a time.
struct alignas(16) ValueGradient {
  float v[4];  // value, d/di, d/dj, d/dk
};

struct RayCastScene {
  int nx = 0, ny = 0, nz = 0;             // voxels, unpadded
  std::ptrdiff_t sy = 0, sz = 0;           // padded strides
  HugeVector<float> data;                  // padded values
  HugeVector<ValueGradient> value_gradient;  // padded values and central differences
  float gradient_max = 1;                  // largest magnitude (context-preserving normalisation)
  int bx = 0, by = 0, bz = 0;              // blocks
  std::vector<float> block_min, block_max; // over each block's cells, dilated by one voxel
  std::vector<std::uint8_t> block_distance;  // 0: visible; d: no visible block within d - 1 (Chebyshev)
  float visible_lo[3] = {0, 0, 0}, visible_hi[3] = {0, 0, 0};  // box of the visible blocks (padded index)
  bool any_visible = true;
  // Visible occupancy cells with a face on invisible space or the volume's border: a ray
  // reaches its first visible sample through one of their faces, so their distances bound
  // where rays start.
  struct ExposedCell {
    float lo[3], hi[3];   // padded index box, within the volume's box
    std::uint8_t faces;   // bit 2a: the low face on axis a is exposed, bit 2a + 1 the high face
  };
  std::vector<ExposedCell> exposed_cells;
  // Occupancy cells: a bit per 4^3-voxel cell of the padded grid, set where a sample in the
  // cell can be visible (its filter taps' value range against the transfer function or the
  // iso-value); their exposed faces bound where rays start.
  int cx = 0, cy = 0, cz = 0;
  struct CellRanges {
    std::vector<float> min, max;           // over the filter taps of every sample in the cell
  };
  CellRanges cells_trilinear, cells_tricubic;
  std::vector<std::uint64_t> cell_visible;
  // The same per padded voxel (the integer part of a sample's position), in the layout of
  // `data`: one bit test replaces the fetch and lookup of a transparent sample. Finer than the
  // cells, it also spares the transparent samples just in front of a surface (with the ray
  // set-up's early exit: DVR 14 %, lit DVR 6 % faster than the cells' bits, interleaved A/B
  // on the 256^3 head).
  HugeVector<std::uint64_t> voxel_visible;
  std::vector<float> ray_start;            // per frame: FrameSetup::ray_start
  TfTables tables;
  SceneLight light = SceneLight::headlight();
};

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

struct Vec3 {
  float x, y, z;
};
inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator*(float s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline float dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 normalised(Vec3 a) {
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

// The per-frame constants of every ray.
struct FrameSetup {
  PinholeCamera camera;
  Eigen::Matrix3f index_from_camera;   // padded index units per mm along a camera direction
  Vec3 camera_in_index{0, 0, 0};       // the eye, padded index coordinates
  Eigen::Matrix3f camera_from_gradient;// index-space gradient -> camera-frame direction
  float box_lo[3], box_hi[3];          // volume box (padded)
  float clip_lo[3], clip_hi[3];        // kept box (padded)
  std::vector<Eigen::Vector4f> planes; // kept half-spaces in padded index coordinates
  bool clipped = false;
  float diagonal_mm = 1;               // for the context-preserving eye distance
  RenderOptions options;
  // Per pixel of `start_rect`, a lower bound of the depth (camera z, mm) where the ray can
  // first meet a visible sample, infinity where it cannot; null when not computed (clipping,
  // the eye among the visible blocks, MIP).
  const float* ray_start = nullptr;
  cv::Rect start_rect;
  float cx = 0, cy = 0, inv_fx = 1, inv_fy = 1;  // the camera's, for ray directions
  bool needs_half = true;  // Blinn's half vector per ray (shaded modes)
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
      : first(r.o + (t0 + jitter * step_mm) * r.d), stride(step_mm * r.d), t_first(t0 + jitter * step_mm),
        step(step_mm) {}
  float param(long n) const { return t_first + float(n) * step; }
  Vec3 position(long n) const {
    const float k = float(n);
    return {first.x + k * stride.x, first.y + k * stride.y, first.z + k * stride.z};
  }
};

// Parameter interval of the ray inside a box and (optionally) the clip planes.
inline bool clipRay(const Ray& r, const float lo[3], const float hi[3], const std::vector<Eigen::Vector4f>* planes,
                    float& t0, float& t1) {
  t0 = 0;
  t1 = kInf;
  const float o[3] = {r.o.x, r.o.y, r.o.z}, d[3] = {r.d.x, r.d.y, r.d.z};
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12f) {
      if (o[a] < lo[a] || o[a] > hi[a]) return false;
      continue;
    }
    float ta = (lo[a] - o[a]) * r.inv_d[a], tb = (hi[a] - o[a]) * r.inv_d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (planes)
    for (const Eigen::Vector4f& p : *planes) {
      const float at0 = p.x() * r.o.x + p.y() * r.o.y + p.z() * r.o.z + p.w();
      const float rate = p.x() * r.d.x + p.y() * r.d.y + p.z() * r.d.z;
      if (std::abs(rate) < 1e-12f) {
        if (at0 < 0) return false;
        continue;
      }
      const float t = -at0 / rate;
      if (rate > 0) t0 = std::max(t0, t);
      else t1 = std::min(t1, t);
    }
  return t1 > t0;
}

inline int blockIndex(const RayCastScene& s, float x, float y, float z) {
  static_assert(kBlock == 8, "block index by shifts");
  const int i = std::clamp((int(x) - kPad) >> 3, 0, s.bx - 1);
  const int j = std::clamp((int(y) - kPad) >> 3, 0, s.by - 1);
  const int k = std::clamp((int(z) - kPad) >> 3, 0, s.bz - 1);
  return (k * s.by + j) * s.bx + i;
}

// Floor and ceiling without libm calls (baseline x86-64 has no rounding instruction).
inline long fastFloor(float x) {
  const long i = long(x);
  return i - (x < float(i));
}
inline long fastCeil(float x) {
  const long i = long(x);
  return i + (x > float(i));
}

// Parameter where the ray leaves the block holding position p (padded coordinates).
inline float blockExit(const Ray& r, float x, float y, float z) {
  const float p[3] = {x, y, z}, o[3] = {r.o.x, r.o.y, r.o.z};
  float t = kInf;
  for (int a = 0; a < 3; ++a) {
    const int b = std::max(0, int(p[a]) - kPad) / kBlock;  // positions are >= 0: truncation is floor
    const float face = float((b + r.positive[a]) * kBlock + kPad);
    t = std::min(t, (face - o[a]) * r.inv_d[a]);
  }
  return t;
}

// Index of the first sample t0 + (n + jitter) step at or after t_start (samples stay on the
// grid of the box entry, so that a start bound changes no sample position).
inline long firstSample(float t_start, float t0, float jitter, float step) {
  return std::max(0L, fastCeil((t_start - t0) / step - jitter));
}

// Index of the first sample t0 + (n + jitter) step at or after t.
inline long nextSample(float t, float t0, float jitter, float step, long current) {
  return std::max(fastCeil((t - t0) / step - jitter), current + 1);
}

// The next sample after leaving an invisible block at distance d: past the block, and past
// the (d - 2) blocks around it that are invisible too (empty-space leaping).
inline long skipEmpty(const Ray& r, int d, float t, float t_exit, float t0, float jitter, float step, long n) {
  const float leap = d >= 2 ? t + (d - 2) * kBlock * r.inv_max_d : t_exit;
  return nextSample(std::max(t_exit, leap), t0, jitter, step, n);
}

// Last sample index whose parameter lies before the block exit (at least n).
inline long lastInBlock(float t_exit, float t0, float jitter, float step, long n, long n_end) {
  return std::min(n_end, std::max(n, fastCeil((t_exit - t0) / step - jitter) - 1));
}

// Irradiance / pi at a unit normal from the light's clamped quadratic.
inline void diffuseQuadratic(const SceneLight& light, float x, float y, float z, float out[3]) {
  const Eigen::Vector4f* q = light.quadratic.data();
  const Eigen::Vector4f e =
      (q[0] + x * q[1] + y * q[2] + z * q[3] + (x * y) * q[4] + (y * z) * q[5] + (x * z) * q[6] + (x * x) * q[7] +
       (y * y) * q[8])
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
  for (int c = 0; c < 3; ++c) rgb[c] = rgb[c] * (mat.ambient + mat.diffuse * diffuse[c]) + spec * s.light.dominant_colour[c];
  if (shading_intensity) *shading_intensity = std::clamp((diffuse[0] + diffuse[1] + diffuse[2]) / 3.0f, 0.0f, 1.0f);
}

struct PixelOut {
  float rgba[4] = {0, 0, 0, 0};
  float depth = std::numeric_limits<float>::quiet_NaN();
};

// DVR family: plain, pre-integrated, lit, context-preserving (kContext implies lighting).
template <bool kTricubic, bool kPreint, bool kLit, bool kContext>
void marchComposite(const RayCastScene& s, const FrameSetup& f, const Ray& r, float t0, float t1, float t_start,
                    float jitter, PixelOut& out) {
  const RenderOptions& o = f.options;
  const float step = float(o.step_mm);
  const long n_end = fastFloor((t1 - t0) / step - jitter);
  // Longer steps through transparent samples can leap over a thin visible layer; with the
  // occupancy cells the transparent space is skipped exactly instead, so they apply only
  // without empty-space skipping.
  const int max_factor = o.adaptive && !o.empty_space_skipping ? std::max(1, int(o.adaptive_max_factor)) : 1;
  const float termination = o.early_termination ? o.termination_opacity : 2.0f;
  float acc[4] = {0, 0, 0, 0};
  bool have_front = false;
  float front = 0;
  long n_prev = -1;
  long hold_until = -1;  // after stepping back, stay at the base step up to the sample that hit
  int factor = 1;
  const bool skip = o.empty_space_skipping;
  const bool fused = (kLit || kContext) && !kTricubic && !o.central_differences;
  bool last_transparent = true;  // the sample before the start bound lies in a transparent cell
  const SampleGrid grid(r, t0, jitter, step);
  for (long n = firstSample(t_start, t0, jitter, step); n <= n_end;) {
    const float t = grid.param(n);
    const auto [x, y, z] = grid.position(n);
    const bool transparent = skip && !sampleVisible(s, x, y, z);
    // A pre-integrated segment ends at this sample, so it is skipped only when the last
    // sample's voxel is transparent too: their ranges share a voxel (`reach`), so both values
    // lie in one transparent interval and so does the segment between them.
    if (transparent && (!kPreint || last_transparent)) {  // transparent for sure: no fetch
      have_front = false;
      const int d = s.block_distance[blockIndex(s, x, y, z)];
      if (d > 0) {  // the whole block is transparent: leap past it and its transparent neighbours
        n = skipEmpty(r, d, t, blockExit(r, x, y, z), t0, jitter, step, n);
        factor = 1;
        continue;
      }
      n_prev = n;
      ++n;
      continue;
    }
    last_transparent = transparent;
    float vg[4];  // value and gradient, fetched together where the sample is lit
    if (fused) {
      // The texels two samples on (prefetches never fault, even past the volume): their lines
      // arrive while this sample is shaded. 12 % on lit DVR; no gain on the 4-byte values.
      const float ta = t + 2 * step;
      const int pi = int(r.o.x + ta * r.d.x), pj = int(r.o.y + ta * r.d.y), pk = int(r.o.z + ta * r.d.z);
      const float* q = s.value_gradient[0].v + 4 * (std::ptrdiff_t(pk) * s.sz + std::ptrdiff_t(pj) * s.sy + pi);
      __builtin_prefetch(q);
      __builtin_prefetch(q + 4 * s.sy);
      __builtin_prefetch(q + 4 * s.sz);
      __builtin_prefetch(q + 4 * (s.sz + s.sy));
      trilinearValueGradient(s, x, y, z, vg);
    }
    const float value = fused ? vg[0] : sampleAt<kTricubic>(s, x, y, z);
    Eigen::Vector4f c;
    if (kPreint) {
      if (!have_front && n > 0) {  // entering from skipped space: the segment starts one step back
        const Vec3 b = grid.position(n - 1);
        front = sampleAt<kTricubic>(s, b.x, b.y, b.z);
        have_front = true;
      }
      const float f_value = have_front ? front : value;
      // A segment whose values all map to zero opacity is transparent: no 2-D lookup (the
      // table is 1 MiB, and its bilinear lookup would bleed in neighbouring bins).
      c = s.tables.anyVisible(std::min(f_value, value), std::max(f_value, value)) ? preintLookup(s.tables, f_value, value)
                                                                                : Eigen::Vector4f::Zero();
    } else {
      c = tableLookup(s.tables, value);
    }
    if (c.w() <= 0) {
      front = value;
      have_front = true;
      n_prev = n;
      if (factor < max_factor && n >= hold_until) factor *= 2;
      n += factor;
      continue;
    }
    if (factor > 1) {  // a long step landed on something: resume at the base step after the last empty sample
      factor = 1;
      hold_until = n;
      n = n_prev + 1;
      have_front = false;
      continue;
    }
    float rgb[3] = {c.x(), c.y(), c.z()};
    float alpha = c.w();
    if (kLit || kContext) {
      const Vec3 g = fused                  ? Vec3{vg[1], vg[2], vg[3]}
                     : o.central_differences ? centralDifferenceAt<kTricubic>(s, x, y, z)
                                             : precomputedGradientAt(s, x, y, z);
      float intensity = 0;
      shade(s, f, r, g, alpha, rgb, kContext ? &intensity : nullptr);
      if (kContext) {
        // Bruckner 2005: alpha = alpha_tf |g|^((kappa_t s (1 - |x - e|) (1 - alpha_acc))^kappa_s).
        const float gm = std::min(1.0f, std::sqrt(dot(g, g)) / s.gradient_max);
        // Distance to the eye, normalised: 0 where the ray enters the (kept) volume, 1 a diagonal on.
        const float eye = std::clamp((t - t0) / f.diagonal_mm, 0.0f, 1.0f);
        const float exponent = std::pow(std::max(0.0f, o.kappa_t * intensity * (1 - eye) * (1 - acc[3])), o.kappa_s);
        const float modulated = alpha * std::pow(gm, exponent);
        const float k = alpha > 0 ? modulated / alpha : 0;
        for (float& v : rgb) v *= k;
        alpha = modulated;
      }
    }
    const float w = 1 - acc[3];
    acc[0] += w * rgb[0];
    acc[1] += w * rgb[1];
    acc[2] += w * rgb[2];
    acc[3] += w * alpha;
    if (std::isnan(out.depth) && acc[3] >= o.depth_opacity) out.depth = t * r.dir_z * 1e-3f;
    if (acc[3] >= termination) break;
    front = value;
    have_front = true;
    n_prev = n;
    ++n;
  }
  std::copy(acc, acc + 4, out.rgba);
}

// Maximum intensity projection; blocks that cannot raise the maximum are skipped.
template <bool kTricubic>
void marchMip(const RayCastScene& s, const FrameSetup& f, const Ray& r, float t0, float t1, float t_start, float jitter,
              PixelOut& out) {
  const RenderOptions& o = f.options;
  const float step = float(o.step_mm);
  const long n_end = fastFloor((t1 - t0) / step - jitter);
  float best = -kInf, best_t = 0;
  for (long n = firstSample(t_start, t0, jitter, step); n <= n_end;) {
    const float t = t0 + (n + jitter) * step;
    const float x = r.o.x + t * r.d.x, y = r.o.y + t * r.d.y, z = r.o.z + t * r.d.z;
    const float t_exit = blockExit(r, x, y, z);
    if (o.empty_space_skipping && s.block_max[blockIndex(s, x, y, z)] <= best) {
      n = nextSample(t_exit, t0, jitter, step, n);
      continue;
    }
    for (const long last = lastInBlock(t_exit, t0, jitter, step, n, n_end); n <= last; ++n) {
      const float ts = t0 + (n + jitter) * step;
      const float value = sampleAt<kTricubic>(s, r.o.x + ts * r.d.x, r.o.y + ts * r.d.y, r.o.z + ts * r.d.z);
      if (value > best) {
        best = value;
        best_t = ts;
      }
    }
  }
  if (best == -kInf) return;
  const TfTables& t = s.tables;
  const Eigen::Vector4f& c = t.raw[tableEntry(t, best)];
  out.rgba[0] = c.x() * c.w();
  out.rgba[1] = c.y() * c.w();
  out.rgba[2] = c.z() * c.w();
  out.rgba[3] = c.w();
  if (c.w() > 0) out.depth = best_t * r.dir_z * 1e-3f;
}

// First crossing of the iso-value, refined by bisection, Blinn-Phong shaded.
template <bool kTricubic>
void marchIso(const RayCastScene& s, const FrameSetup& f, const Ray& r, float t0, float t1, float t_start, float jitter,
              PixelOut& out) {
  const RenderOptions& o = f.options;
  const float step = float(o.step_mm);
  const float iso = o.iso_value;
  const long n_end = fastFloor((t1 - t0) / step - jitter);
  const long n_start = firstSample(t_start, t0, jitter, step);
  // A parameter known to lie below the iso-value (or the segment start); everything before
  // the start bound is.
  const SampleGrid grid(r, t0, jitter, step);
  float t_before = n_start > 0 ? grid.param(n_start - 1) : t0;
  float t_hit = -1;
  const bool skip = o.empty_space_skipping;
  for (long n = n_start; n <= n_end; ++n) {
    const float t = grid.param(n);
    const auto [x, y, z] = grid.position(n);
    if (skip && !sampleVisible(s, x, y, z)) {  // below the iso-value for sure
      const int d = s.block_distance[blockIndex(s, x, y, z)];
      if (d > 0) {
        n = skipEmpty(r, d, t, blockExit(r, x, y, z), t0, jitter, step, n) - 1;
        t_before = std::max(t0, grid.param(n));
      } else {
        t_before = t;
      }
      continue;
    }
    if (sampleAt<kTricubic>(s, x, y, z) >= iso) {
      t_hit = t;
      break;
    }
    t_before = t;
  }
  if (t_hit < 0) return;
  float lo = t_before, hi = t_hit;
  for (int i = 0; i < 12 && lo < hi; ++i) {
    const float mid = 0.5f * (lo + hi);
    const float v = sampleAt<kTricubic>(s, r.o.x + mid * r.d.x, r.o.y + mid * r.d.y, r.o.z + mid * r.d.z);
    (v >= iso ? hi : lo) = mid;
  }
  const float hx = r.o.x + hi * r.d.x, hy = r.o.y + hi * r.d.y, hz = r.o.z + hi * r.d.z;
  const Vec3 g = o.central_differences ? centralDifferenceAt<kTricubic>(s, hx, hy, hz) : precomputedGradientAt(s, hx, hy, hz);
  float rgb[3] = {o.iso_colour.x(), o.iso_colour.y(), o.iso_colour.z()};
  shade(s, f, r, g, 1.0f, rgb, nullptr);
  std::copy(rgb, rgb + 3, out.rgba);
  out.rgba[3] = 1;
  out.depth = hi * r.dir_z * 1e-3f;
}

// First parameter where unclipped DVR reaches the depth opacity, or infinity (Algorithm 5).
float firstOpaqueHit(const RayCastScene& s, const FrameSetup& f, const Ray& r, float t0, float t1) {
  const float step = float(f.options.step_mm);
  float acc = 0;
  for (float t = t0; t <= t1; t += step) {
    const float x = r.o.x + t * r.d.x, y = r.o.y + t * r.d.y, z = r.o.z + t * r.d.z;
    if (s.block_distance[blockIndex(s, x, y, z)] > 0) continue;
    if (f.options.mode == RenderMode::IsoSurface) {
      if (trilinear(s, x, y, z) >= f.options.iso_value) return t;
      continue;
    }
    acc += (1 - acc) * tableLookup(s.tables, trilinear(s, x, y, z)).w();
    if (acc >= f.options.depth_opacity) return t;
  }
  return kInf;
}

using RayKernel = void (*)(const RayCastScene&, const FrameSetup&, const Ray&, float, float, float, float, PixelOut&);

// Per-pixel jitter in [0, 1): an integer hash of pixel and seed.
inline float jitterAt(int u, int v, std::uint32_t seed) {
  std::uint32_t h = std::uint32_t(u) * 0x8da6b343u ^ std::uint32_t(v) * 0xd8163841u ^ seed * 0xcb1ab31fu;
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return (h >> 8) * (1.0f / 16777216.0f);
}

// A pixel's ray, ready to march.
struct PixelRay {
  Ray r;
  float t0, t1, t_start, jitter;
};

// Sets up the ray of pixel (u, v); false when it cannot see a visible sample. The start bound
// comes first: about half the pixels inside the screen bounds miss every visible block.
inline bool setupRay(const RayCastScene& s, const FrameSetup& f, int u, int v, PixelRay& out) {
  float bound = -kInf;
  if (f.ray_start) {
    bound = f.ray_start[(v - f.start_rect.y) * f.start_rect.width + (u - f.start_rect.x)];
    if (bound == kInf) return false;  // misses every visible block
  }
  const float px = (float(u) - f.cx) * f.inv_fx, py = (float(v) - f.cy) * f.inv_fy;
  const float len = std::sqrt(px * px + py * py + 1.0f), inv_len = 1.0f / len;
  bound *= len;  // the depth bound as a distance along this ray
  const Vec3 dir{px * inv_len, py * inv_len, inv_len};
  const Eigen::Matrix3f& m = f.index_from_camera;
  Ray& r = out.r;
  r.o = f.camera_in_index;
  const float d[3] = {m(0, 0) * dir.x + m(0, 1) * dir.y + m(0, 2) * dir.z,
                      m(1, 0) * dir.x + m(1, 1) * dir.y + m(1, 2) * dir.z,
                      m(2, 0) * dir.x + m(2, 1) * dir.y + m(2, 2) * dir.z};
  r.d = {d[0], d[1], d[2]};
  float inv_max_d = kInf;
  for (int a = 0; a < 3; ++a) {
    r.inv_d[a] = std::abs(d[a]) > 1e-12f ? 1.0f / d[a] : (d[a] >= 0 ? 1e30f : -1e30f);
    r.positive[a] = d[a] > 0;
    inv_max_d = std::min(inv_max_d, std::abs(r.inv_d[a]));  // 1 / the largest |d|
  }
  r.inv_max_d = inv_max_d;
  r.to_eye = {-dir.x, -dir.y, -dir.z};
  if (f.needs_half) {
    const Eigen::Vector3f half = (s.light.dominant_direction - Eigen::Vector3f(dir.x, dir.y, dir.z)).normalized();
    r.half = {half.x(), half.y(), half.z()};
  } else {
    r.half = {0, 0, 0};
  }
  r.dir_z = dir.z;
  if (!clipRay(r, f.clip_lo, f.clip_hi, f.clipped ? &f.planes : nullptr, out.t0, out.t1)) return false;
  if (f.clipped && f.options.occlude_clipped_interior) {
    float u0, u1;
    clipRay(r, f.box_lo, f.box_hi, nullptr, u0, u1);
    const float hit = firstOpaqueHit(s, f, r, u0, u1);
    if (hit < out.t0 - 1e-3f) return false;  // the first opaque sample was clipped away: discard the ray
  }
  out.t_start = std::max(out.t0, bound);
  out.jitter = f.options.jitter ? jitterAt(u, v, f.options.jitter_seed) : 0.0f;
  return true;
}

// Writes a row of pixels past the caches (non-temporal stores), where the destination is
// 16-byte aligned: the 6 MB a frame writes would otherwise evict the volume's lines.
__attribute__((noinline)) void streamRow(const cv::Vec4f* rgba, const float* depth, int n, cv::Vec4f* rgba_out,
                                         float* depth_out) {
#if defined(__SSE2__)
  int i = 0;
  if ((reinterpret_cast<std::uintptr_t>(rgba_out) & 15) == 0)
    for (; i < n; ++i) _mm_stream_ps(rgba_out[i].val, _mm_load_ps(rgba[i].val));
  std::copy(rgba + i, rgba + n, rgba_out + i);
  i = 0;
  if ((reinterpret_cast<std::uintptr_t>(depth_out) & 15) == 0)
    for (; i + 4 <= n; i += 4) _mm_stream_ps(depth_out + i, _mm_load_ps(depth + i));
  std::copy(depth + i, depth + n, depth_out + i);
#else
  std::copy(rgba, rgba + n, rgba_out);
  std::copy(depth, depth + n, depth_out);
#endif
}

// One screen rectangle (at most kTile wide) with one kernel; pixels outside `bounds` cannot
// see the volume. Each row is gathered here and streamed out: 6 % faster DVR, 4 % lit DVR
// than stores into the images (interleaved A/B on the 256^3 head).
constexpr int kTile = 32;
inline void renderTileBody(const RayCastScene& s, const FrameSetup& f, RayKernel kernel, cv::Rect rect,
                           cv::Rect bounds, cv::Mat& rgba_out, cv::Mat& depth_out) {
  alignas(64) cv::Vec4f rgba[kTile];
  alignas(64) float depth[kTile];
  PixelRay rays[kTile];
  int columns[kTile];
  for (int v = rect.y; v < rect.br().y; ++v) {
    // The row's rays are set up first, away from the marches: their divisions and square
    // roots overlap instead of delaying each march's first sample.
    int n = 0;
    for (int u = rect.x; u < rect.br().x; ++u) {
      rgba[u - rect.x] = cv::Vec4f(0, 0, 0, 0);
      depth[u - rect.x] = std::numeric_limits<float>::quiet_NaN();
      if (bounds.contains(cv::Point(u, v)) && setupRay(s, f, u, v, rays[n])) columns[n++] = u - rect.x;
    }
    for (int i = 0; i < n; ++i) {
      PixelOut p;
      const PixelRay& pr = rays[i];
      kernel(s, f, pr.r, pr.t0, pr.t1, pr.t_start, pr.jitter, p);
      rgba[columns[i]] = cv::Vec4f(p.rgba[0], p.rgba[1], p.rgba[2], p.rgba[3]);
      depth[columns[i]] = p.depth;
    }
    streamRow(rgba, depth, rect.width, rgba_out.ptr<cv::Vec4f>(v) + rect.x, depth_out.ptr<float>(v) + rect.x);
  }
#if defined(__SSE2__)
  _mm_sfence();  // the streamed rows are visible before the frame completes
#endif
}

using TileRenderer = void (*)(const RayCastScene&, const FrameSetup&, RayKernel, cv::Rect, cv::Rect, cv::Mat&,
                              cv::Mat&);

// Every tile renderer is compiled for x86-64-v3 (AVX2, FMA) and the baseline, its kernel
// inlined, and the loader picks what the CPU runs (ifunc). With the rays set up a row at a
// time, that is faster for every mode: DVR 5 %, iso-surfaces 10 %, MIP 15 % (EPYC).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define MARVIS_MULTIVERSIONED __attribute__((target_clones("arch=x86-64-v3", "default"), flatten))
#else
#define MARVIS_MULTIVERSIONED
#endif
// The kernel argument is unused (kKernel is inlined); dropping it from the signature measured
// 7 % slower DVR, a code-layout effect.
template <RayKernel kKernel>
MARVIS_MULTIVERSIONED void renderTileMultiversioned(const RayCastScene& s, const FrameSetup& f, RayKernel,
                                                    cv::Rect rect, cv::Rect bounds, cv::Mat& rgba, cv::Mat& depth) {
  renderTileBody(s, f, kKernel, rect, bounds, rgba, depth);
}

struct Renderer {
  TileRenderer tile;
  RayKernel kernel;
};

template <RayKernel kKernel>
Renderer renderer() {
  return {renderTileMultiversioned<kKernel>, kKernel};
}

template <bool kTricubic>
Renderer compositeRenderer(const RenderOptions& o) {
  if (o.mode == RenderMode::ContextPreserving)
    return o.pre_integrated ? renderer<marchComposite<kTricubic, true, true, true>>()
                            : renderer<marchComposite<kTricubic, false, true, true>>();
  if (o.lighting)
    return o.pre_integrated ? renderer<marchComposite<kTricubic, true, true, false>>()
                            : renderer<marchComposite<kTricubic, false, true, false>>();
  return o.pre_integrated ? renderer<marchComposite<kTricubic, true, false, false>>()
                          : renderer<marchComposite<kTricubic, false, false, false>>();
}

Renderer chooseRenderer(const RenderOptions& o) {
  if (o.mode == RenderMode::Mip) return o.tricubic ? renderer<marchMip<true>>() : renderer<marchMip<false>>();
  if (o.mode == RenderMode::IsoSurface)
    return o.tricubic ? renderer<marchIso<true>>() : renderer<marchIso<false>>();
  return o.tricubic ? compositeRenderer<true>(o) : compositeRenderer<false>(o);
}

// Per pixel of `rect`, the least depth (camera z, mm) of an exposed cell facing it whose
// projection covers the pixel: no ray meets a visible sample before it. A ray reaches that
// depth at z / dir_z, tighter than a bounding sphere's distance (DVR 2 % faster). False when
// the bound does not hold (a cell straddles the eye plane).
bool rayStartBounds(const RayCastScene& s, const FrameSetup& f, const Eigen::Matrix3f& camera_from_index,
                    const Eigen::Vector3f& camera_offset, const cv::Rect& rect, std::size_t begin, std::size_t end,
                    float* start) {
  std::fill(start, start + rect.area(), kInf);
  const PinholeCamera& c = f.camera;
  const float eye[3] = {f.camera_in_index.x, f.camera_in_index.y, f.camera_in_index.z};
  for (std::size_t e = begin; e < end; ++e) {
    const RayCastScene::ExposedCell& b = s.exposed_cells[e];
    bool facing = false;
    for (int a = 0; a < 3 && !facing; ++a)
      facing = ((b.faces >> (2 * a)) & 1 && eye[a] < b.lo[a]) || ((b.faces >> (2 * a + 1)) & 1 && eye[a] > b.hi[a]);
    if (!facing) continue;  // every ray enters it through a face it shares with another visible cell
    float z_min = kInf;  // no point of the cell is nearer in depth
    float u0 = kInf, v0 = kInf, u1 = -kInf, v1 = -kInf;
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3f p((corner & 1) ? b.hi[0] : b.lo[0], (corner & 2) ? b.hi[1] : b.lo[1],
                              (corner & 4) ? b.hi[2] : b.lo[2]);
      const Eigen::Vector3f q = camera_from_index * p + camera_offset;
      if (q.z() <= 1e-3f) return false;
      const float u = float(c.fx) * q.x() / q.z() + float(c.cx);
      const float v = float(c.fy) * q.y() / q.z() + float(c.cy);
      u0 = std::min(u0, u);
      u1 = std::max(u1, u);
      v0 = std::min(v0, v);
      v1 = std::max(v1, v);
      z_min = std::min(z_min, q.z());
    }
    // Pixel centres (integers) in [u0, u1] x [v0, v1], with a pixel to spare for rounding.
    const int x0 = std::max(rect.x, int(fastFloor(u0))), x1 = std::min(rect.br().x, int(fastCeil(u1)) + 1);
    const int y0 = std::max(rect.y, int(fastFloor(v0))), y1 = std::min(rect.br().y, int(fastCeil(v1)) + 1);
    for (int y = y0; y < y1; ++y) {
      float* row = start + std::size_t(y - rect.y) * rect.width - rect.x;
      for (int x = x0; x < x1; ++x) row[x] = std::min(row[x], z_min);
    }
  }
  return true;
}

// Screen rectangle that can see the kept box; the whole image when a corner is behind the eye.
cv::Rect screenBounds(const FrameSetup& f, const Eigen::Matrix3f& camera_from_index, const Eigen::Vector3f& t_camera) {
  const PinholeCamera& c = f.camera;
  float u0 = kInf, v0 = kInf, u1 = -kInf, v1 = -kInf;
  for (int corner = 0; corner < 8; ++corner) {
    const Eigen::Vector3f p((corner & 1) ? f.clip_hi[0] : f.clip_lo[0], (corner & 2) ? f.clip_hi[1] : f.clip_lo[1],
                            (corner & 4) ? f.clip_hi[2] : f.clip_lo[2]);
    const Eigen::Vector3f q = camera_from_index * p + t_camera;  // mm in the camera frame
    if (q.z() <= 1e-3f) return cv::Rect(0, 0, c.width, c.height);
    const float u = float(c.fx * q.x() / q.z() + c.cx), v = float(c.fy * q.y() / q.z() + c.cy);
    u0 = std::min(u0, u);
    u1 = std::max(u1, u);
    v0 = std::min(v0, v);
    v1 = std::max(v1, v);
  }
  const int x0 = std::max(0, int(std::floor(u0)) - 1), y0 = std::max(0, int(std::floor(v0)) - 1);
  const int x1 = std::min(c.width, int(std::ceil(u1)) + 2), y1 = std::min(c.height, int(std::ceil(v1)) + 2);
  if (x1 <= x0 || y1 <= y0) return cv::Rect();
  return cv::Rect(x0, y0, x1 - x0, y1 - y0);
}

}  // namespace

// ---------------------------------------------------------------------------------------
SceneLight SceneLight::headlight() {
  const Eigen::Vector3f dir = Eigen::Vector3f(0.0f, -0.3f, -1.0f).normalized();
  return fromFunction([&](const Eigen::Vector3f& n) { return Eigen::Vector3f::Constant(std::max(0.0f, n.dot(dir))); },
                      dir, Eigen::Vector3f::Ones());
}

Eigen::Vector3f SceneLight::octDecode(float u, float v) {
  float x = 2 * u - 1, y = 2 * v - 1;
  const float z = 1 - std::abs(x) - std::abs(y);
  if (z < 0) {
    const float ox = x;
    x = (1 - std::abs(y)) * (ox >= 0 ? 1 : -1);
    y = (1 - std::abs(ox)) * (y >= 0 ? 1 : -1);
  }
  return Eigen::Vector3f(x, y, z).normalized();
}

bool SceneLight::acceptQuadratic(const std::vector<Eigen::Vector3f>& normals, const std::vector<Eigen::Vector3f>& values) {
  auto terms = [](const Eigen::Vector3f& n) {
    Eigen::Matrix<double, 9, 1> t;
    t << 1, n.x(), n.y(), n.z(), n.x() * n.y(), n.y() * n.z(), n.x() * n.z(), n.x() * n.x(), n.y() * n.y();
    return t;
  };
  quadratic.assign(9, Eigen::Vector4f::Zero());
  float largest = 0;
  for (const Eigen::Vector3f& v : values) largest = std::max(largest, v.cwiseAbs().maxCoeff());
  if (largest == 0) return true;  // black: q = 0
  for (int c = 0; c < 3; ++c) {
    // Least squares over the directions the function lights; they must span the 9 terms.
    std::vector<int> lit;
    for (std::size_t i = 0; i < values.size(); ++i)
      if (values[i][c] > 1e-6f * largest) lit.push_back(int(i));
    if (lit.empty()) continue;  // this channel is black
    if (lit.size() < 30) return false;
    Eigen::MatrixXd a(lit.size(), 9);
    Eigen::VectorXd b(lit.size());
    for (std::size_t r = 0; r < lit.size(); ++r) {
      a.row(r) = terms(normals[lit[r]]).transpose();
      b[r] = values[lit[r]][c];
    }
    const Eigen::VectorXd q = a.colPivHouseholderQr().solve(b);
    for (int k = 0; k < 9; ++k) quadratic[k][c] = float(q[k]);
  }
  for (std::size_t i = 0; i < normals.size(); ++i) {
    float e[3];
    diffuseQuadratic(*this, normals[i].x(), normals[i].y(), normals[i].z(), e);
    for (int c = 0; c < 3; ++c)
      if (std::abs(e[c] - values[i][c]) > 1e-4f * largest) return false;
  }
  return true;
}

void SceneLight::scaleDiffuse(float scale) {
  for (Eigen::Vector3f& e : irradiance) e *= scale;
  for (Eigen::Vector4f& q : quadratic) q *= scale;
}

Eigen::Vector3f SceneLight::diffuseAt(const Eigen::Vector3f& n) const {
  Eigen::Vector3f out;
  diffuseLookup(*this, n.x(), n.y(), n.z(), out.data());
  return out;
}

// Runs of consecutive transparent entries in the 1-D table (anyVisible's sense).
int transparentRuns(const TfTables& t) {
  int runs = 0;
  bool in_run = false;
  for (std::size_t i = 0; i + 1 < t.opacity_prefix.size(); ++i) {
    const bool transparent = t.opacity_prefix[i + 1] == t.opacity_prefix[i];
    runs += transparent && !in_run;
    in_run = transparent;
  }
  return runs;
}

// Chebyshev distance (in blocks) to the nearest visible block, capped: d = 0 visible.
void computeBlockDistance(RayCastScene& s, const std::vector<std::uint8_t>& visible) {
  constexpr std::uint8_t kCap = 16, kUnset = 255;
  auto& dist = s.block_distance;
  for (std::size_t b = 0; b < visible.size(); ++b) dist[b] = visible[b] ? 0 : kUnset;
  for (std::uint8_t level = 1; level < kCap; ++level) {
    bool changed = false;
    for (int k = 0; k < s.bz; ++k)
      for (int j = 0; j < s.by; ++j)
        for (int i = 0; i < s.bx; ++i) {
          std::uint8_t& d = dist[(std::size_t(k) * s.by + j) * s.bx + i];
          if (d != kUnset) continue;
          for (int dk = -1; dk <= 1 && d == kUnset; ++dk)
            for (int dj = -1; dj <= 1 && d == kUnset; ++dj)
              for (int di = -1; di <= 1; ++di) {
                const int a = i + di, b = j + dj, c = k + dk;
                if (a < 0 || b < 0 || c < 0 || a >= s.bx || b >= s.by || c >= s.bz) continue;
                if (dist[(std::size_t(c) * s.by + b) * s.bx + a] == level - 1) {
                  d = level;
                  changed = true;
                  break;
                }
              }
        }
    if (!changed) break;
  }
  for (std::uint8_t& d : dist)
    if (d == kUnset) d = kCap;  // farther than the cap: at least kCap
  // Rays are clipped to the visible blocks' box: outside it every sample is transparent.
  int lo[3] = {s.bx, s.by, s.bz}, hi[3] = {-1, -1, -1};
  for (int k = 0; k < s.bz; ++k)
    for (int j = 0; j < s.by; ++j)
      for (int i = 0; i < s.bx; ++i)
        if (visible[(std::size_t(k) * s.by + j) * s.bx + i]) {
          const int b[3] = {i, j, k};
          for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], b[a]);
            hi[a] = std::max(hi[a], b[a]);
          }
        }
  s.any_visible = hi[0] >= 0;
  for (int a = 0; a < 3; ++a) {
    s.visible_lo[a] = float(kPad + lo[a] * kBlock);
    s.visible_hi[a] = float(kPad + (hi[a] + 1) * kBlock);
  }
}

// The visible cells with a face on an invisible cell or the volume's border, clipped to the
// volume's box (padded index [kPad, kPad + n - 1] per axis).
void findExposedCells(RayCastScene& s) {
  constexpr int kCell = 1 << kCellShift;
  const float box_hi[3] = {float(kPad + s.nx - 1), float(kPad + s.ny - 1), float(kPad + s.nz - 1)};
  const int n[3] = {s.cx, s.cy, s.cz};
  // A cell counts as visible when its bit is set and it overlaps the box.
  auto visible = [&](const int c[3]) {
    for (int a = 0; a < 3; ++a)
      if (c[a] < 0 || c[a] >= n[a] || float((c[a] + 1) * kCell) <= float(kPad) || float(c[a] * kCell) > box_hi[a])
        return false;
    const std::size_t i = (std::size_t(c[2]) * s.cy + c[1]) * s.cx + c[0];
    return ((s.cell_visible[i >> 6] >> (i & 63)) & 1u) != 0;
  };
  s.exposed_cells.clear();
  for (int k = 0; k < s.cz; ++k)
    for (int j = 0; j < s.cy; ++j)
      for (int i = 0; i < s.cx; ++i) {
        const int c[3] = {i, j, k};
        if (!visible(c)) continue;
        RayCastScene::ExposedCell e{};
        for (int a = 0; a < 3; ++a) {
          int below[3] = {i, j, k}, above[3] = {i, j, k};
          --below[a];
          ++above[a];
          if (!visible(below)) e.faces |= std::uint8_t(1u << (2 * a));
          if (!visible(above)) e.faces |= std::uint8_t(2u << (2 * a));
          e.lo[a] = std::max(float(c[a] * kCell), float(kPad));
          e.hi[a] = std::min(float((c[a] + 1) * kCell), box_hi[a]);
        }
        if (e.faces) s.exposed_cells.push_back(e);
      }
}

// Value range over the filter taps of every occupancy cell: cell c holds the samples whose
// integer part lies in [4c, 4c + 3]; trilinear taps reach one voxel further, tri-cubic taps
// one below and three above (`below`, `above`). Separable windowed min/max, axis by axis.
void computeCellRanges(const RayCastScene& s, int px, int py, int pz, int below, int above,
                       RayCastScene::CellRanges& out) {
  constexpr int kCell = 1 << kCellShift;
  auto window = [&](int c, int n, int& lo, int& hi) {
    lo = std::max(0, c * kCell - below);
    hi = std::min(n - 1, c * kCell + kCell - 1 + above);
  };
  std::vector<float> min_x(std::size_t(s.cx) * py * pz), max_x(min_x.size());
  for (int k = 0; k < pz; ++k)
    for (int j = 0; j < py; ++j) {
      const float* row = s.data.data() + k * s.sz + j * s.sy;
      for (int c = 0; c < s.cx; ++c) {
        int lo, hi;
        window(c, px, lo, hi);
        const auto mm = std::minmax_element(row + lo, row + hi + 1);
        const std::size_t o = (std::size_t(k) * py + j) * s.cx + c;
        min_x[o] = *mm.first;
        max_x[o] = *mm.second;
      }
    }
  std::vector<float> min_y(std::size_t(s.cx) * s.cy * pz), max_y(min_y.size());
  for (int k = 0; k < pz; ++k)
    for (int c = 0; c < s.cy; ++c) {
      int lo, hi;
      window(c, py, lo, hi);
      for (int i = 0; i < s.cx; ++i) {
        float mn = kInf, mx = -kInf;
        for (int j = lo; j <= hi; ++j) {
          const std::size_t o = (std::size_t(k) * py + j) * s.cx + i;
          mn = std::min(mn, min_x[o]);
          mx = std::max(mx, max_x[o]);
        }
        min_y[(std::size_t(k) * s.cy + c) * s.cx + i] = mn;
        max_y[(std::size_t(k) * s.cy + c) * s.cx + i] = mx;
      }
    }
  const std::size_t cells = std::size_t(s.cx) * s.cy * s.cz;
  out.min.assign(cells, kInf);
  out.max.assign(cells, -kInf);
  for (int c = 0; c < s.cz; ++c) {
    int lo, hi;
    window(c, pz, lo, hi);
    for (int k = lo; k <= hi; ++k)
      for (std::size_t ij = 0; ij < std::size_t(s.cx) * s.cy; ++ij) {
        const std::size_t o = std::size_t(c) * s.cx * s.cy + ij, in = std::size_t(k) * s.cx * s.cy + ij;
        out.min[o] = std::min(out.min[o], min_y[in]);
        out.max[o] = std::max(out.max[o], max_y[in]);
      }
  }
}

// Per padded voxel i (per axis), whether a value over voxels [i - reach, i + 1 + reach] can
// be visible: `visible(lo, hi)` on their range. Separable min/max over each z-slice, then
// across a ring of slices; the two threads take halves of the slices.
template <class Visible>
void computeVoxelVisibility(RayCastScene& s, int reach, Visible visible) {
  const int px = s.nx + 2 * kPad, py = s.ny + 2 * kPad, pz = s.nz + 2 * kPad;
  const int width = 2 * reach + 2;  // voxels per axis in a window
  s.voxel_visible.assign((s.data.size() + 63) / 64, 0);
  auto window = [&](int i, int n, int& lo, int& hi) {
    lo = std::max(0, i - reach);
    hi = std::min(n - 1, i + 1 + reach);
  };
  // Range over a slice's x and y windows into min/max (px * py each).
  auto slice_ranges = [&](int k, std::vector<float>& row_min, std::vector<float>& row_max, float* min, float* max) {
    for (int j = 0; j < py; ++j) {
      const float* v = s.data.data() + k * s.sz + j * s.sy;
      for (int i = 0; i < px; ++i) {
        int lo, hi;
        window(i, px, lo, hi);
        float a = v[lo], b = v[lo];
        for (int q = lo + 1; q <= hi; ++q) {
          a = std::min(a, v[q]);
          b = std::max(b, v[q]);
        }
        row_min[std::size_t(j) * px + i] = a;
        row_max[std::size_t(j) * px + i] = b;
      }
    }
    for (int j = 0; j < py; ++j) {
      int lo, hi;
      window(j, py, lo, hi);
      float* mn = min + std::size_t(j) * px;
      float* mx = max + std::size_t(j) * px;
      std::copy_n(row_min.data() + std::size_t(lo) * px, px, mn);
      std::copy_n(row_max.data() + std::size_t(lo) * px, px, mx);
      for (int q = lo + 1; q <= hi; ++q)
        for (int i = 0; i < px; ++i) {
          mn[i] = std::min(mn[i], row_min[std::size_t(q) * px + i]);
          mx[i] = std::max(mx[i], row_max[std::size_t(q) * px + i]);
        }
    }
  };
  auto run = [&](int k_begin, int k_end) {
    const std::size_t area = std::size_t(px) * py;
    std::vector<float> row_min(area), row_max(area), ring_min(area * width), ring_max(area * width);
    std::vector<float> mn(px), mx(px);
    int ring_next = -1;  // next slice to enter the ring
    for (int k = k_begin; k < k_end; ++k) {
      int lo, hi;
      window(k, pz, lo, hi);
      for (ring_next = std::max(ring_next, lo); ring_next <= hi; ++ring_next) {
        const std::size_t slot = std::size_t(ring_next % width) * area;
        slice_ranges(ring_next, row_min, row_max, ring_min.data() + slot, ring_max.data() + slot);
      }
      for (int j = 0; j < py; ++j) {
        const std::size_t row = std::size_t(j) * px;
        std::copy_n(ring_min.data() + std::size_t(lo % width) * area + row, px, mn.data());
        std::copy_n(ring_max.data() + std::size_t(lo % width) * area + row, px, mx.data());
        for (int q = lo + 1; q <= hi; ++q) {
          const float* a = ring_min.data() + std::size_t(q % width) * area + row;
          const float* b = ring_max.data() + std::size_t(q % width) * area + row;
          for (int i = 0; i < px; ++i) {
            mn[i] = std::min(mn[i], a[i]);
            mx[i] = std::max(mx[i], b[i]);
          }
        }
        // Bits of the row; a word shared with the other thread's first or last row is or-ed
        // atomically.
        const std::size_t first = std::size_t(k) * s.sz + std::size_t(j) * s.sy;
        std::uint64_t word = 0;
        std::size_t word_index = first >> 6;
        for (int i = 0; i < px; ++i) {
          const std::size_t c = first + i;
          if ((c >> 6) != word_index) {
            if (word) __atomic_fetch_or(&s.voxel_visible[word_index], word, __ATOMIC_RELAXED);
            word = 0;
            word_index = c >> 6;
          }
          if (visible(mn[i], mx[i])) word |= std::uint64_t(1) << (c & 63);
        }
        if (word) __atomic_fetch_or(&s.voxel_visible[word_index], word, __ATOMIC_RELAXED);
      }
    }
  };
  std::thread other(run, pz / 2, pz);
  run(0, pz / 2);
  other.join();
}

RayCaster::RayCaster(const Volume& volume) : scene_(new RayCastScene) {
  if (volume.size.minCoeff() < 2 || volume.data.size() != volume.voxelCount())
    throw std::invalid_argument("RayCaster needs a volume with at least 2 voxels along each axis");
  volume_ = volume;
  volume_.data.clear();
  volume_.data.shrink_to_fit();
  RayCastScene& s = *scene_;
  s.nx = volume.size.x();
  s.ny = volume.size.y();
  s.nz = volume.size.z();
  const int px = s.nx + 2 * kPad, py = s.ny + 2 * kPad, pz = s.nz + 2 * kPad;
  s.sy = px;
  s.sz = std::ptrdiff_t(px) * py;
  s.data.resize(std::size_t(s.sz) * pz);
  auto src = [&](int i, int j, int k) {
    return volume.at(std::clamp(i, 0, s.nx - 1), std::clamp(j, 0, s.ny - 1), std::clamp(k, 0, s.nz - 1));
  };
  for (int k = 0; k < pz; ++k)
    for (int j = 0; j < py; ++j)
      for (int i = 0; i < px; ++i) s.data[k * s.sz + j * s.sy + i] = src(i - kPad, j - kPad, k - kPad);
  const auto mm = std::minmax_element(volume.data.begin(), volume.data.end());
  min_value_ = *mm.first;
  max_value_ = *mm.second;

  // Central differences per voxel (one-sided at the border through the replicated pad).
  s.value_gradient.resize(s.data.size());
  float mag_max = 0;
  for (int k = 0; k < pz; ++k)
    for (int j = 0; j < py; ++j)
      for (int i = 0; i < px; ++i) {
        const std::ptrdiff_t c = k * s.sz + j * s.sy + i;
        float* vg = s.value_gradient[c].v;
        vg[0] = s.data[c];
        vg[1] = vg[2] = vg[3] = 0;
        if (i == 0 || j == 0 || k == 0 || i == px - 1 || j == py - 1 || k == pz - 1) continue;
        vg[1] = 0.5f * (s.data[c + 1] - s.data[c - 1]);
        vg[2] = 0.5f * (s.data[c + s.sy] - s.data[c - s.sy]);
        vg[3] = 0.5f * (s.data[c + s.sz] - s.data[c - s.sz]);
        mag_max = std::max(mag_max, vg[1] * vg[1] + vg[2] * vg[2] + vg[3] * vg[3]);
      }
  s.gradient_max = mag_max > 0 ? std::sqrt(mag_max) : 1.0f;

  // Blocks of 8^3 cells; ranges over the voxels any filter tap of those cells reads.
  s.bx = (s.nx - 1) / kBlock + 1;
  s.by = (s.ny - 1) / kBlock + 1;
  s.bz = (s.nz - 1) / kBlock + 1;
  const std::size_t blocks = std::size_t(s.bx) * s.by * s.bz;
  s.block_min.assign(blocks, kInf);
  s.block_max.assign(blocks, -kInf);
  for (int bk = 0; bk < s.bz; ++bk)
    for (int bj = 0; bj < s.by; ++bj)
      for (int bi = 0; bi < s.bx; ++bi) {
        float lo = kInf, hi = -kInf;
        for (int k = bk * kBlock - 1; k <= bk * kBlock + kBlock + 2; ++k)
          for (int j = bj * kBlock - 1; j <= bj * kBlock + kBlock + 2; ++j)
            for (int i = bi * kBlock - 1; i <= bi * kBlock + kBlock + 2; ++i) {
              const float v = src(i, j, k);
              lo = std::min(lo, v);
              hi = std::max(hi, v);
            }
        const std::size_t b = (std::size_t(bk) * s.by + bj) * s.bx + bi;
        s.block_min[b] = lo;
        s.block_max[b] = hi;
      }
  s.block_distance.assign(blocks, 0);
  constexpr int kCell = 1 << kCellShift;
  s.cx = (px + kCell - 1) / kCell;
  s.cy = (py + kCell - 1) / kCell;
  s.cz = (pz + kCell - 1) / kCell;
  computeCellRanges(s, px, py, pz, 0, 1, s.cells_trilinear);
  computeCellRanges(s, px, py, pz, 1, 3, s.cells_tricubic);
  s.cell_visible.assign((std::size_t(s.cx) * s.cy * s.cz + 63) / 64, ~std::uint64_t(0));
}

RayCaster::~RayCaster() { delete scene_; }

void RayCaster::setTransferFunction(const TransferFunction& tf) {
  tf_ = tf.absolute(min_value_, max_value_);
  tf_set_ = true;
  ++tf_version_;
}

void RayCaster::setLight(const SceneLight& light) {
  if (light.irradiance.size() != std::size_t(SceneLight::kMapSize * SceneLight::kMapSize) ||
      !(light.quadratic.empty() || light.quadratic.size() == 9))
    throw std::invalid_argument("SceneLight without an irradiance table");
  scene_->light = light;
}

void RayCaster::prepareTables(const RenderOptions& o) {
  if (!tf_set_) throw std::logic_error("RayCaster::render before setTransferFunction");
  const bool preint = o.pre_integrated && o.mode != RenderMode::Mip && o.mode != RenderMode::IsoSurface;
  if (tables_version_ == tf_version_ && tables_step_ == o.step_mm && (tables_preint_ || !preint)) return;
  // 1024 entries (16 KiB) stay in the L1 cache; 4 HU apart over a CT range of 4000 HU.
  scene_->tables = buildTfTables(tf_, min_value_, max_value_, o.step_mm, 1024, preint ? 256 : 0);
  tables_version_ = tf_version_;
  tables_step_ = o.step_mm;
  tables_preint_ = preint;
}

void RayCaster::render(const PinholeCamera& camera, const Eigen::Isometry3d& camera_from_volume,
                       const RenderOptions& options, RenderResult& out) {
  if (camera.width <= 0 || camera.height <= 0 || !(camera.fx > 0) || !(camera.fy > 0))
    throw std::invalid_argument("RayCaster::render: invalid camera intrinsics");
  if (!(options.step_mm > 1e-3)) throw std::invalid_argument("RayCaster::render: step_mm must be > 0.001");
  prepareTables(options);
  RayCastScene& s = *scene_;

  // Block visibility for this mode and its distance field, when either changed.
  const bool iso_mode = options.mode == RenderMode::IsoSurface;
  // Pre-integrated segments: consecutive samples lie up to step / spacing voxels apart per
  // axis; ranges reaching that many voxels further, less one, overlap each other's taps. With
  // one transparent run in the table any two transparent values bound a transparent segment,
  // and the ranges need not reach further.
  const bool preint = options.pre_integrated && !iso_mode && options.mode != RenderMode::Mip;
  const double voxels_per_step = options.step_mm / volume_.spacing.minCoeff();
  const int reach = preint && transparentRuns(s.tables) > 1 ? std::clamp(int(std::ceil(voxels_per_step)) - 1, 0, 32) : 0;
  const VisibilityKey key{tables_version_, iso_mode, iso_mode ? options.iso_value : 0.0f, options.tricubic,
                          reach};
  if (!(key == visibility_key_)) {
    std::vector<std::uint8_t> visible(s.block_distance.size());
    for (std::size_t b = 0; b < visible.size(); ++b)
      visible[b] = iso_mode ? s.block_max[b] >= options.iso_value : s.tables.anyVisible(s.block_min[b], s.block_max[b]);
    computeBlockDistance(s, visible);
    const RayCastScene::CellRanges& cells = options.tricubic ? s.cells_tricubic : s.cells_trilinear;
    std::fill(s.cell_visible.begin(), s.cell_visible.end(), 0);
    for (std::size_t c = 0; c < cells.min.size(); ++c)
      if (iso_mode ? cells.max[c] >= options.iso_value : s.tables.anyVisible(cells.min[c], cells.max[c]))
        s.cell_visible[c >> 6] |= std::uint64_t(1) << (c & 63);
    findExposedCells(s);
    const float iso = options.iso_value;
    const TfTables& t = s.tables;
    const int taps = options.tricubic ? 1 : 0;  // tri-cubic taps reach one voxel further each way
    if (iso_mode) computeVoxelVisibility(s, reach + taps, [iso](float, float hi) { return hi >= iso; });
    else computeVoxelVisibility(s, reach + taps, [&t](float lo, float hi) { return t.anyVisible(lo, hi); });
    visibility_key_ = key;
  }

  FrameSetup f;
  f.camera = camera;
  f.options = options;
  f.cx = float(camera.cx);
  f.cy = float(camera.cy);
  f.inv_fx = float(1.0 / camera.fx);
  f.inv_fy = float(1.0 / camera.fy);
  f.needs_half = options.mode == RenderMode::IsoSurface || options.mode == RenderMode::ContextPreserving || options.lighting;
  // index (padded) = A^-1 (R^T (t r - 1000 t_cam) - origin) + pad, with t in mm along unit r.
  const Eigen::Matrix3d A = volume_.direction * volume_.spacing.asDiagonal();
  const Eigen::Matrix3d A_inv = A.inverse();
  const Eigen::Matrix3d R = camera_from_volume.linear();
  const Eigen::Vector3d t_cam_mm = camera_from_volume.translation() * 1000.0;
  f.index_from_camera = (A_inv * R.transpose()).cast<float>();
  const Eigen::Vector3d eye = A_inv * (-R.transpose() * t_cam_mm - volume_.origin) + Eigen::Vector3d::Constant(kPad);
  f.camera_in_index = {float(eye.x()), float(eye.y()), float(eye.z())};
  f.camera_from_gradient = (R * A_inv.transpose()).cast<float>();  // normals: also for a scaled (non-orthonormal) frame
  const int n[3] = {s.nx, s.ny, s.nz};
  for (int a = 0; a < 3; ++a) {
    f.box_lo[a] = kPad;
    f.box_hi[a] = float(kPad + n[a] - 1);
    f.clip_lo[a] = f.box_lo[a];
    f.clip_hi[a] = f.box_hi[a];
    if (options.clip_box) {
      f.clip_lo[a] = float(kPad + std::clamp(options.clip_min[a], 0.0, 1.0) * (n[a] - 1));
      f.clip_hi[a] = float(kPad + std::clamp(options.clip_max[a], 0.0, 1.0) * (n[a] - 1));
    }
  }
  // Planes n . x + c >= 0 in physical mm -> in padded index p: (A^T n) . (p - pad) + n . o + c.
  for (const ClipPlane& p : options.clip_planes) {
    const Eigen::Vector3d ni = A.transpose() * p.normal;
    const double c = p.normal.dot(volume_.origin) + p.offset - ni.sum() * kPad;
    f.planes.emplace_back(float(ni.x()), float(ni.y()), float(ni.z()), float(c));
  }
  f.clipped = options.clip_box || !options.clip_planes.empty();
  if (options.mode != RenderMode::Mip) {
    for (int a = 0; a < 3; ++a) {
      f.clip_lo[a] = std::max(f.clip_lo[a], s.visible_lo[a]);
      f.clip_hi[a] = std::min(f.clip_hi[a], s.visible_hi[a]);
    }
  }
  f.diagonal_mm = float((A * Eigen::Vector3d(n[0] - 1, n[1] - 1, n[2] - 1)).norm());
  for (int i = 0; i <= FrameSetup::kSpecularEntries; ++i)
    f.specular[i] = std::pow(float(i) / FrameSetup::kSpecularEntries, options.material.shininess);

  out.rgba.create(camera.height, camera.width, CV_32FC4);
  out.depth.create(camera.height, camera.width, CV_32FC1);
  // Camera-frame mm of a padded index position, for the screen bounds.
  const Eigen::Matrix3f camera_from_index = (R * A).cast<float>();
  const Eigen::Vector3f camera_offset = (R * (volume_.origin - A * Eigen::Vector3d::Constant(kPad)) + t_cam_mm).cast<float>();
  const bool nothing = options.mode != RenderMode::Mip && !s.any_visible;
  const cv::Rect bounds = nothing ? cv::Rect() : screenBounds(f, camera_from_index, camera_offset);
  const Renderer renderer = chooseRenderer(options);
  // Rays start at the exposed blocks' distance bound unless the bound may not hold.
  const bool eye_among_visible = f.camera_in_index.x >= s.visible_lo[0] && f.camera_in_index.x <= s.visible_hi[0] &&
                                 f.camera_in_index.y >= s.visible_lo[1] && f.camera_in_index.y <= s.visible_hi[1] &&
                                 f.camera_in_index.z >= s.visible_lo[2] && f.camera_in_index.z <= s.visible_hi[2];
  const int threads = std::clamp(options.threads, 1, 64);
  if (options.empty_space_skipping && !f.clipped && options.mode != RenderMode::Mip && !eye_among_visible &&
      bounds.area() > 0) {
    // Each thread splats a share of the cells into its own buffer; the minimum is the bound.
    const std::size_t area = std::size_t(bounds.area()), cells = s.exposed_cells.size();
    s.ray_start.resize(area * threads);
    std::vector<char> valid(threads, 1);
    auto splat = [&](int t) {
      valid[t] = rayStartBounds(s, f, camera_from_index, camera_offset, bounds, cells * t / threads,
                                cells * (t + 1) / threads, s.ray_start.data() + area * t);
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(splat, t);
    splat(0);
    for (std::thread& t : pool) t.join();
    float* start = s.ray_start.data();
    for (int t = 1; t < threads; ++t)
      for (std::size_t i = 0; i < area; ++i) start[i] = std::min(start[i], start[area * t + i]);
    if (std::all_of(valid.begin(), valid.end(), [](char v) { return v != 0; })) {
      f.ray_start = start;
      f.start_rect = bounds;
    }
  }

  const int tiles_x = (camera.width + kTile - 1) / kTile, tiles_y = (camera.height + kTile - 1) / kTile;
  std::atomic<int> next_tile{0};
  auto work = [&] {
    for (int tile; (tile = next_tile.fetch_add(1)) < tiles_x * tiles_y;) {
      const cv::Rect rect = cv::Rect((tile % tiles_x) * kTile, (tile / tiles_x) * kTile, kTile, kTile) &
                            cv::Rect(0, 0, camera.width, camera.height);
      renderer.tile(s, f, renderer.kernel, rect, bounds, out.rgba, out.depth);
    }
  };
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
}

float RayCaster::sampleTrilinear(const Eigen::Vector3f& index) const {
  return trilinear(*scene_, index.x() + kPad, index.y() + kPad, index.z() + kPad);
}

float RayCaster::sampleTricubic(const Eigen::Vector3f& index) const {
  return tricubic(*scene_, index.x() + kPad, index.y() + kPad, index.z() + kPad);
}

Eigen::Vector3f RayCaster::centralDifferenceGradient(const Eigen::Vector3f& index) const {
  const Vec3 g = centralDifferenceAt<false>(*scene_, index.x() + kPad, index.y() + kPad, index.z() + kPad);
  return {g.x, g.y, g.z};
}

Eigen::Vector3f RayCaster::precomputedGradient(const Eigen::Vector3f& index) const {
  const Vec3 g = precomputedGradientAt(*scene_, index.x() + kPad, index.y() + kPad, index.z() + kPad);
  return {g.x, g.y, g.z};
}

void blendOver(const cv::Mat& rgba, const cv::Mat& rgb8, cv::Mat& out) {
  if (rgba.type() != CV_32FC4 || rgb8.type() != CV_8UC3 || rgba.size() != rgb8.size())
    throw std::invalid_argument("blendOver: needs CV_32FC4 and CV_8UC3 images of one size");
  out.create(rgb8.size(), CV_8UC3);
  for (int v = 0; v < rgb8.rows; ++v) {
    const cv::Vec4f* a = rgba.ptr<cv::Vec4f>(v);
    const cv::Vec3b* b = rgb8.ptr<cv::Vec3b>(v);
    cv::Vec3b* o = out.ptr<cv::Vec3b>(v);
    for (int u = 0; u < rgb8.cols; ++u)
      for (int c = 0; c < 3; ++c)
        o[u][c] = cv::saturate_cast<uchar>(255.0f * std::min(1.0f, a[u][c]) + (1 - a[u][3]) * b[u][c]);
  }
}

cv::Mat toRgba8(const cv::Mat& rgba) {
  cv::Mat out(rgba.size(), CV_8UC4);
  for (int v = 0; v < rgba.rows; ++v) {
    const cv::Vec4f* a = rgba.ptr<cv::Vec4f>(v);
    cv::Vec4b* o = out.ptr<cv::Vec4b>(v);
    for (int u = 0; u < rgba.cols; ++u) {
      const float alpha = a[u][3];
      const float k = alpha > 1e-6f ? 255.0f / alpha : 0.0f;
      o[u] = cv::Vec4b(cv::saturate_cast<uchar>(a[u][0] * k), cv::saturate_cast<uchar>(a[u][1] * k),
                       cv::saturate_cast<uchar>(a[u][2] * k), cv::saturate_cast<uchar>(alpha * 255.0f));
    }
  }
  return out;
}

}  // namespace marvis_render
