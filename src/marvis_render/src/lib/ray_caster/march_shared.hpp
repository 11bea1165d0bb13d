// Per-ray kernels: a ray's interval in the kept box, empty-space skipping over blocks, the
// marches of every mode (DVR with its pre-integrated, lit and context-preserving variants,
// MIP, iso-surface), Algorithm 5's first opaque hit, and the set-up of a pixel's ray. Inline
// templates over plain structs; the CPU dispatch (render_cpu.cpp) loops over pixels with them.
#pragma once

#include "lighting_shared.hpp"

#include <cstdint>

namespace marvis_render::ray_cast {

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
      if (rate > 0)
        t0 = std::max(t0, t);
      else
        t1 = std::min(t1, t);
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
      c = s.tables.anyVisible(std::min(f_value, value), std::max(f_value, value))
              ? preintLookup(s.tables, f_value, value)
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
      const Vec3 g = fused                   ? Vec3{vg[1], vg[2], vg[3]}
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
  const Vec3 g =
      o.central_differences ? centralDifferenceAt<kTricubic>(s, hx, hy, hz) : precomputedGradientAt(s, hx, hy, hz);
  float rgb[3] = {o.iso_colour.x(), o.iso_colour.y(), o.iso_colour.z()};
  shade(s, f, r, g, 1.0f, rgb, nullptr);
  std::copy(rgb, rgb + 3, out.rgba);
  out.rgba[3] = 1;
  out.depth = hi * r.dir_z * 1e-3f;
}

// First parameter where unclipped DVR reaches the depth opacity, or infinity (Algorithm 5).
inline float firstOpaqueHit(const RayCastScene& s, const FrameSetup& f, const Ray& r, float t0, float t1) {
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

}  // namespace marvis_render::ray_cast
