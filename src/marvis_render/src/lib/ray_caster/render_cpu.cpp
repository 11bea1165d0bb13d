// The CPU dispatch of the ray caster (InfiniTAM's CPU/ loops): the kernel chosen per mode and
// option, compiled per instruction set; the screen bounds and the rays' start bounds; the
// image cut into tiles that OpenMP threads take in turn.
#include "march_shared.hpp"
#include "visibility.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace marvis_render::ray_cast {
namespace {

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
inline void renderTileBody(const RayCastScene& s, const FrameSetup& f, RayKernel kernel, cv::Rect rect, cv::Rect bounds,
                           cv::Mat& rgba_out, cv::Mat& depth_out) {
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
  if (o.mode == RenderMode::IsoSurface) return o.tricubic ? renderer<marchIso<true>>() : renderer<marchIso<false>>();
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
    float z_min = kInf;     // no point of the cell is nearer in depth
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
}  // namespace marvis_render::ray_cast

namespace marvis_render {

using namespace ray_cast;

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
  const int reach =
      preint && transparentRuns(s.tables) > 1 ? std::clamp(int(std::ceil(voxels_per_step)) - 1, 0, 32) : 0;
  const VisibilityKey key{tables_version_, iso_mode, iso_mode ? options.iso_value : 0.0f, options.tricubic, reach};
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
    if (iso_mode)
      computeVoxelVisibility(s, reach + taps, [iso](float, float hi) { return hi >= iso; });
    else
      computeVoxelVisibility(s, reach + taps, [&t](float lo, float hi) { return t.anyVisible(lo, hi); });
    visibility_key_ = key;
  }

  FrameSetup f;
  f.camera = camera;
  f.options = options;
  f.cx = float(camera.cx);
  f.cy = float(camera.cy);
  f.inv_fx = float(1.0 / camera.fx);
  f.inv_fy = float(1.0 / camera.fy);
  f.needs_half =
      options.mode == RenderMode::IsoSurface || options.mode == RenderMode::ContextPreserving || options.lighting;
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
  const Eigen::Vector3f camera_offset =
      (R * (volume_.origin - A * Eigen::Vector3d::Constant(kPad)) + t_cam_mm).cast<float>();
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
#pragma omp parallel for num_threads(threads) schedule(static, 1)
    for (int t = 0; t < threads; ++t)
      valid[t] = rayStartBounds(s, f, camera_from_index, camera_offset, bounds, cells * t / threads,
                                cells * (t + 1) / threads, s.ray_start.data() + area * t);
    float* start = s.ray_start.data();
    for (int t = 1; t < threads; ++t)
      for (std::size_t i = 0; i < area; ++i) start[i] = std::min(start[i], start[area * t + i]);
    if (std::all_of(valid.begin(), valid.end(), [](char v) { return v != 0; })) {
      f.ray_start = start;
      f.start_rect = bounds;
    }
  }

  // Tiles in turn to whichever thread is free: their costs differ by orders of magnitude.
  const int tiles_x = (camera.width + kTile - 1) / kTile, tiles_y = (camera.height + kTile - 1) / kTile;
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (int tile = 0; tile < tiles_x * tiles_y; ++tile) {
    const cv::Rect rect = cv::Rect((tile % tiles_x) * kTile, (tile / tiles_x) * kTile, kTile, kTile) &
                          cv::Rect(0, 0, camera.width, camera.height);
    renderer.tile(s, f, renderer.kernel, rect, bounds, out.rgba, out.depth);
  }
}

}  // namespace marvis_render
