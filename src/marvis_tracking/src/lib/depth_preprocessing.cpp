#include "marvis_tracking/depth_preprocessing.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <stdexcept>
#include <utility>

namespace marvis_tracking {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

void requireDepth(const cv::Mat& depth, const char* what) {
  if (depth.type() != CV_32FC1) throw std::invalid_argument(std::string(what) + ": expected CV_32FC1 depth in metres");
}

}  // namespace

cv::Mat depthToMetres(const cv::Mat& mm) {
  if (mm.type() != CV_16UC1) throw std::invalid_argument("depthToMetres: expected 16UC1 millimetres");
  cv::Mat m;
  mm.convertTo(m, CV_32FC1, 0.001);
  return m;
}

namespace {

// exp(-a) for a >= 0 (NaN counts as large), to 2e-7 relative: 2^(-a log2 e) split into an
// integer power of two, built in the exponent bits, and 2^f, |f| <= 1/2, from its Taylor
// series. No branch and no table, so that the loops calling it vectorise: a table's gathers
// and the per-neighbour branches kept the filter scalar.
inline float negExp(float a) {
  const float x = -1.44269504f * (a < 80.f ? a : 80.f);  // in [-115.5, 0]
  const int i = int(x - 0.5f);                             // rounds x to the nearest integer (x <= 0)
  const float y = (x - float(i)) * 0.693147181f;           // f ln 2, |y| <= 0.347
  const float p =
      1.f + y * (1.f + y * (0.5f + y * (1.f / 6 + y * (1.f / 24 + y * (1.f / 120 + y * (1.f / 720))))));
  const std::int32_t bits = (i + 127) << 23;  // 2^i, i >= -116: a normal float
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

// The first and last column of a row where `valid` holds (first > last: none): the row
// kernels work only between them.
template <typename Pixel, typename Valid>
std::pair<int, int> validSpan(const Pixel* row, int cols, Valid valid) {
  int first = 0, last = cols - 1;
  while (first <= last && !valid(row[first])) ++first;
  while (last >= first && !valid(row[last])) --last;
  return {first, last};
}

// One output row of the bilateral filter. The window's offsets are the outer loops and the
// row the inner one, so that each offset's weights are computed across the row in SIMD lanes;
// only the columns between the row's first and last valid pixel are worked on.
void bilateralRow(const cv::Mat& depth, int v, const float* spatial, int r, float inv_range, float* sum,
                  float* weight, float* dst) {
  const float* centre = depth.ptr<float>(v);
  const auto [first, last] = validSpan(centre, depth.cols, [](float z) { return z > 0; });
  if (first > last) return;
  std::fill(sum + first, sum + last + 1, 0.f);
  std::fill(weight + first, weight + last + 1, 0.f);
  const int width = 2 * r + 1;
  for (int y = std::max(0, v - r); y <= std::min(depth.rows - 1, v + r); ++y) {
    const float* row = depth.ptr<float>(y);
    for (int du = -r; du <= r; ++du) {
      const float ws = spatial[(y - v + r) * width + du + r];
      if (ws == 0) continue;  // outside the disk
      const int u0 = std::max(first, -du), u1 = std::min(last + 1, depth.cols - du);
      for (int u = u0; u < u1; ++u) {
        const float zn = row[u + du], d = zn - centre[u];
        const float w = ws * negExp(d * d * inv_range);
        const float kept = zn > 0 ? w : 0.f;  // a missing or NaN neighbour does not count
        sum[u] += kept * (zn > 0 ? zn : 0.f);
        weight[u] += kept;
      }
    }
  }
  for (int u = first; u <= last; ++u) dst[u] = centre[u] > 0 ? sum[u] / weight[u] : 0.f;
}

}  // namespace

cv::Mat bilateralFilterDepth(const cv::Mat& depth, const BilateralParams& p) {
  requireDepth(depth, "bilateralFilterDepth");
  cv::Mat out(depth.size(), CV_32FC1, cv::Scalar(0));
  const int r = p.radius, width = 2 * r + 1;
  // Spatial weights once per call: exp(-(du^2 + dv^2) / (2 sigma_d^2)).
  std::vector<float> spatial(std::size_t(width * width));
  for (int dv = -r; dv <= r; ++dv)
    for (int du = -r; du <= r; ++du)
      spatial[std::size_t((dv + r) * width + du + r)] =
          p.disk && du * du + dv * dv > r * r ? 0.f : std::exp(-(du * du + dv * dv) / (2 * p.sigma_d * p.sigma_d));
  const float inv_range = 1.0f / (2 * p.sigma_c * p.sigma_c);
#pragma omp parallel
  {
    std::vector<float> sum(std::size_t(depth.cols)), weight(std::size_t(depth.cols));
#pragma omp for schedule(static)
    for (int v = 0; v < depth.rows; ++v)
      bilateralRow(depth, v, spatial.data(), r, inv_range, sum.data(), weight.data(), out.ptr<float>(v));
  }
  return out;
}

void cutBeyond(cv::Mat& depth, float z_max) {
  requireDepth(depth, "cutBeyond");
  for (int v = 0; v < depth.rows; ++v) {
    float* row = depth.ptr<float>(v);
    // A select and a store to every pixel, not a store to some: that loop runs in SIMD lanes.
    for (int u = 0; u < depth.cols; ++u) row[u] = row[u] <= z_max ? row[u] : 0.f;  // also clears NaN
  }
}

void eraseAtEdges(const cv::Mat& depth, int radius, float jump_m, cv::Mat& out) {
  requireDepth(depth, "eraseAtEdges");
  if (out.data == depth.data) throw std::invalid_argument("eraseAtEdges: out must not share the depth's memory");
  if (radius > 254) throw std::invalid_argument("eraseAtEdges: radius_px above 254");  // gaps are bytes
  radius = std::max(radius, 0);
  const int rows = depth.rows, cols = depth.cols;
  out.create(rows, cols, CV_32FC1);
  out.setTo(0);
  // Only around the pixels with depth: anything farther from them is a hole, and its edges
  // are more than the radius from any depth.
  const cv::Rect box = depthBounds(depth);
  if (box.empty()) return;
  const cv::Rect roi = cv::Rect(box.x - radius - 1, box.y - radius - 1, box.width + 2 * radius + 2,
                                box.height + 2 * radius + 2) & cv::Rect(0, 0, cols, rows);
  // Per pixel, how many columns away (capped at radius + 1) the nearest edge of its row lies;
  // a pixel stays if no row within the radius has one that near.
  const int far = radius + 1;
  cv::Mat row_gap(roi.height, roi.width, CV_8UC1);
  for (int v = roi.y; v < roi.y + roi.height; ++v) {
    const float* up = depth.ptr<float>(std::max(v - 1, 0));
    const float* at = depth.ptr<float>(v);
    const float* down = depth.ptr<float>(std::min(v + 1, rows - 1));
    uint8_t* gap = row_gap.ptr<uint8_t>(v - roi.y) - roi.x;  // gap[u] is pixel (u, v)'s
    int since = far;  // columns since the last edge, left to right
    for (int u = roi.x; u < roi.x + roi.width; ++u) {
      const float z = at[u];
      bool edge = !(z > 0);
      for (int du = -1; du <= 1 && !edge; ++du) {
        const int n = std::clamp(u + du, 0, cols - 1);
        for (const float zn : {up[n], at[n], down[n]})
          if (zn > 0 && std::abs(zn - z) > jump_m) edge = true;  // a hole is an edge itself
      }
      since = edge ? 0 : std::min(since + 1, far);
      gap[u] = uint8_t(since);
    }
    since = far;
    for (int u = roi.x + roi.width - 1; u >= roi.x; --u) {  // and right to left
      since = gap[u] == 0 ? 0 : std::min(since + 1, far);
      gap[u] = uint8_t(std::min(int(gap[u]), since));
    }
  }
  std::vector<uint8_t> nearest(std::size_t(box.width));  // over the rows within the radius
  for (int v = box.y; v < box.y + box.height; ++v) {
    std::fill(nearest.begin(), nearest.end(), uint8_t(far));
    const int r0 = std::max(v - radius, roi.y), r1 = std::min(v + radius, roi.y + roi.height - 1);
    for (int r = r0; r <= r1; ++r) {
      const uint8_t* gap = row_gap.ptr<uint8_t>(r - roi.y) + (box.x - roi.x);
      for (int i = 0; i < box.width; ++i) nearest[std::size_t(i)] = std::min(nearest[std::size_t(i)], gap[i]);
    }
    const float* at = depth.ptr<float>(v) + box.x;
    float* o = out.ptr<float>(v) + box.x;
    for (int i = 0; i < box.width; ++i) o[i] = nearest[std::size_t(i)] > radius && at[i] > 0 ? at[i] : 0.f;
  }
}

cv::Rect depthBounds(const cv::Mat& depth) {
  requireDepth(depth, "depthBounds");
  int x0 = depth.cols, x1 = -1, y0 = depth.rows, y1 = -1;
  for (int v = 0; v < depth.rows; ++v) {
    const float* row = depth.ptr<float>(v);
    int holding = 0;
    for (int u = 0; u < depth.cols; ++u) holding += row[u] > 0 ? 1 : 0;
    if (!holding) continue;
    y0 = std::min(y0, v), y1 = v;
    const auto [first, last] = validSpan(row, depth.cols, [](float z) { return z > 0; });
    x0 = std::min(x0, first), x1 = std::max(x1, last);
  }
  return x1 < 0 ? cv::Rect() : cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
}

cv::Mat vertexMap(const cv::Mat& depth, const PinholeCameraf& K) {
  cv::Mat out;
  vertexMap(depth, K, out);
  return out;
}

void vertexMap(const cv::Mat& depth, const PinholeCameraf& K, cv::Mat& out) {
  requireDepth(depth, "vertexMap");
  out.create(depth.size(), CV_32FC3);
#pragma omp parallel for schedule(static)
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    cv::Vec3f* dst = out.ptr<cv::Vec3f>(v);
    for (int u = 0; u < depth.cols; ++u) {
      const float z = d[u];
      dst[u] = z > 0 ? cv::Vec3f((u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, z) : cv::Vec3f(kNaN, kNaN, kNaN);
    }
  }
}

namespace {
// smallestEigenvector's arithmetic without branches (selects), so that it runs in SIMD lanes
// over a row; the same operations in the same order, so the same bits as one call at a time.
inline bool smallestEigenvectorKernel(float c0, float c1, float c2, float c3, float c4, float c5, float& nx,
                                      float& ny, float& nz) {
  // Scaled to unit trace, so that the products below neither underflow nor depend on units.
  const float trace = c0 + c3 + c5;
  const bool positive = trace > 0;
  const float s = 1.f / (positive ? trace : 1.f);
  const float xx = c0 * s, xy = c1 * s, xz = c2 * s, yy = c3 * s, yz = c4 * s, zz = c5 * s;
  // adj(C) = l1 l2 e0 e0' + l0 l2 e1 e1' + l0 l1 e2 e2', where a surface patch has l0 << l1 <= l2.
  float m0 = yy * zz - yz * yz, m1 = xz * yz - xy * zz, m2 = xy * yz - xz * yy, m3 = xx * zz - xz * xz,
        m4 = xy * xz - xx * yz, m5 = xx * yy - xy * xy;  // 00 01 02 11 12 22
  const bool spread = (m0 > 1e-6f) | (m3 > 1e-6f) | (m5 > 1e-6f);  // else collinear points: l1 ~ 0 too
  // Squared four times (adj^16, rescaled to unit trace each time): e1 and e2 shrink against
  // e0 by (l0 / l1)^16, 1.5e-5 even where l0 is half of l1. Fixed work.
#pragma GCC unroll 4
  for (int k = 0; k < 4; ++k) {
    const float q0 = m0 * m0 + m1 * m1 + m2 * m2, q1 = m0 * m1 + m1 * m3 + m2 * m4, q2 = m0 * m2 + m1 * m4 + m2 * m5,
                q3 = m1 * m1 + m3 * m3 + m4 * m4, q4 = m1 * m2 + m3 * m4 + m4 * m5, q5 = m2 * m2 + m4 * m4 + m5 * m5;
    const float inv = 1.f / (q0 + q3 + q5);
    m0 = q0 * inv, m1 = q1 * inv, m2 = q2 * inv, m3 = q3 * inv, m4 = q4 * inv, m5 = q5 * inv;
  }
  // Now ~ e0 e0': its column with the largest diagonal is e0, scaled.
  const bool first = (m0 >= m3) & (m0 >= m5), second = !first & (m3 >= m5);
  const float x = first ? m0 : second ? m1 : m2;
  const float y = first ? m1 : second ? m3 : m4;
  const float z = first ? m2 : second ? m4 : m5;
  const float inv = 1.f / std::sqrt(x * x + y * y + z * z);
  nx = x * inv, ny = y * inv, nz = z * inv;
  const float sum = nx + ny + nz;
  return positive & spread & (sum - sum == 0.f);  // finite: inf - inf and NaN are not 0
}
}  // namespace

bool smallestEigenvector(const float c[6], float n[3]) {
  return smallestEigenvectorKernel(c[0], c[1], c[2], c[3], c[4], c[5], n[0], n[1], n[2]);
}

cv::Mat normalMap(const cv::Mat& vertices, int radius, float max_distance) {
  cv::Mat out;
  normalMap(vertices, out, radius, max_distance);
  return out;
}

namespace {

// The sums of one normal-map row: per column, the valid neighbours' count and the sums of
// their offsets from the centre vertex and of the offsets' products (six: symmetric).
struct NeighbourSums {
  // new[], not a vector: a vector's storage may be null, and pointers that may be null kept
  // the vectoriser off the loops.
  // The row read (q), the sums, the centres (c), the normals found (e) and whether each holds.
  enum Plane { kQx, kQy, kQz, kN, kSx, kSy, kSz, kXx, kXy, kXz, kYy, kYz, kZz, kCx, kCy, kCz, kEx, kEy, kEz, kOk, kPlanes };
  explicit NeighbourSums(int cols) : planes(new float[std::size_t(kPlanes) * std::size_t(cols)]), cols(cols) {}
  float* plane(Plane k) { return planes.get() + std::size_t(k) * std::size_t(cols); }
  std::unique_ptr<float[]> planes;
  int cols;
};

// Adds the window's neighbours in one row, at horizontal offsets -radius..radius, to the sums
// of the centres in columns [first, last]. Offsets are the outer loop and columns the inner one,
// and a neighbour out of reach adds zeros: the same sums, in the same order, as a loop that
// skips it, but in SIMD lanes. Separate restrict arguments: GCC vectorises this loop only so.
void accumulateNeighbours(const float* __restrict qx, const float* __restrict qy, const float* __restrict qz,
                          const float* __restrict cx, const float* __restrict cy, const float* __restrict cz,
                          float* __restrict n, float* __restrict sx, float* __restrict sy, float* __restrict sz,
                          float* __restrict xx, float* __restrict xy, float* __restrict xz, float* __restrict yy,
                          float* __restrict yz, float* __restrict zz, int first, int last, int radius, int cols,
                          float max_d2) {
  for (int du = -radius; du <= radius; ++du) {
    const int u0 = std::max(first, -du), u1 = std::min(last + 1, cols - du);
    for (int u = u0; u < u1; ++u) {
      const float dx0 = qx[u + du] - cx[u], dy0 = qy[u + du] - cy[u], dz0 = qz[u + du] - cz[u];
      const bool near = dx0 * dx0 + dy0 * dy0 + dz0 * dz0 <= max_d2;  // NaN fails the test too
      const float dx = near ? dx0 : 0.f, dy = near ? dy0 : 0.f, dz = near ? dz0 : 0.f;
      n[u] += near ? 1.f : 0.f;
      sx[u] += dx;
      sy[u] += dy;
      sz[u] += dz;
      xx[u] += dx * dx;
      xy[u] += dx * dy;
      xz[u] += dx * dz;
      yy[u] += dy * dy;
      yz[u] += dy * dz;
      zz[u] += dz * dz;
    }
  }
}

// Per column of a row, the covariance of the neighbours about their mean and its smallest
// eigenvector, in SIMD lanes (ok: 1 where it holds). Where fewer than 5 neighbours count, the
// lanes compute garbage that the caller ignores.
void rowNormals(const float* __restrict n, const float* __restrict sx, const float* __restrict sy,
                const float* __restrict sz, const float* __restrict xx, const float* __restrict xy,
                const float* __restrict xz, const float* __restrict yy, const float* __restrict yz,
                const float* __restrict zz, float* __restrict ex, float* __restrict ey, float* __restrict ez,
                float* __restrict ok, int first, int last) {
  for (int u = first; u <= last; ++u) {
    // Covariance about the mean (offsets of at most max_distance, so float keeps it to ~1e-12 m^2).
    const float inv = 1.f / n[u], mx = sx[u] * inv, my = sy[u] * inv, mz = sz[u] * inv;
    float nx, ny, nz;
    const bool holds =
        smallestEigenvectorKernel(xx[u] * inv - mx * mx, xy[u] * inv - mx * my, xz[u] * inv - mx * mz,
                                  yy[u] * inv - my * my, yz[u] * inv - my * mz, zz[u] * inv - mz * mz, nx, ny, nz);
    ex[u] = nx, ey[u] = ny, ez[u] = nz;
    ok[u] = holds ? 1.f : 0.f;
  }
}

void normalRow(const cv::Mat& vertices, int v, int radius, float max_d2, NeighbourSums& s, cv::Vec3f* out_row) {
  const cv::Vec3f* centre_row = vertices.ptr<cv::Vec3f>(v);
  const auto [first, last] =
      validSpan(centre_row, vertices.cols, [](const cv::Vec3f& c) { return !std::isnan(c[2]); });
  if (first > last) return;
  using S = NeighbourSums;
  for (int k = S::kN; k <= S::kZz; ++k) std::fill_n(s.plane(S::Plane(k)) + first, last - first + 1, 0.f);
  float *cx = s.plane(S::kCx), *cy = s.plane(S::kCy), *cz = s.plane(S::kCz);
  for (int u = first; u <= last; ++u) cx[u] = centre_row[u][0], cy[u] = centre_row[u][1], cz[u] = centre_row[u][2];
  const int cols = vertices.cols;
  float *qx = s.plane(S::kQx), *qy = s.plane(S::kQy), *qz = s.plane(S::kQz);
  for (int y = std::max(0, v - radius); y <= std::min(vertices.rows - 1, v + radius); ++y) {
    const cv::Vec3f* row = vertices.ptr<cv::Vec3f>(y);
    for (int u = std::max(0, first - radius); u <= std::min(cols - 1, last + radius); ++u)
      qx[u] = row[u][0], qy[u] = row[u][1], qz[u] = row[u][2];
    accumulateNeighbours(qx, qy, qz, cx, cy, cz, s.plane(S::kN), s.plane(S::kSx), s.plane(S::kSy), s.plane(S::kSz),
                         s.plane(S::kXx), s.plane(S::kXy), s.plane(S::kXz), s.plane(S::kYy), s.plane(S::kYz),
                         s.plane(S::kZz), first, last, radius, cols, max_d2);
  }
  const float *n = s.plane(S::kN), *sx = s.plane(S::kSx), *sy = s.plane(S::kSy), *sz = s.plane(S::kSz),
              *xx = s.plane(S::kXx), *xy = s.plane(S::kXy), *xz = s.plane(S::kXz), *yy = s.plane(S::kYy),
              *yz = s.plane(S::kYz), *zz = s.plane(S::kZz);
  float *ex = s.plane(S::kEx), *ey = s.plane(S::kEy), *ez = s.plane(S::kEz), *ok = s.plane(S::kOk);
  rowNormals(n, sx, sy, sz, xx, xy, xz, yy, yz, zz, ex, ey, ez, ok, first, last);
  for (int u = first; u <= last; ++u) {
    const cv::Vec3f& c = centre_row[u];
    if (std::isnan(c[2]) || n[u] < 5 || !(ok[u] > 0)) continue;
    float normal[3] = {ex[u], ey[u], ez[u]};
    if (normal[0] * c[0] + normal[1] * c[1] + normal[2] * c[2] > 0)  // face the camera
      normal[0] = -normal[0], normal[1] = -normal[1], normal[2] = -normal[2];
    out_row[u] = cv::Vec3f(normal[0], normal[1], normal[2]);
  }
}

}  // namespace

void normalMap(const cv::Mat& vertices, cv::Mat& out, int radius, float max_distance) {
  if (vertices.type() != CV_32FC3) throw std::invalid_argument("normalMap: expected CV_32FC3 vertices");
  out.create(vertices.size(), CV_32FC3);
  out.setTo(cv::Scalar::all(kNaN));
  const float max_d2 = max_distance * max_distance;
#pragma omp parallel
  {
    NeighbourSums sums(vertices.cols);
#pragma omp for schedule(dynamic, 8)
    for (int v = 0; v < vertices.rows; ++v) normalRow(vertices, v, radius, max_d2, sums, out.ptr<cv::Vec3f>(v));
  }
}

std::vector<cv::Mat> depthPyramid(const cv::Mat& depth, int levels, float sigma_c) {
  requireDepth(depth, "depthPyramid");
  std::vector<cv::Mat> pyramid{depth};
  for (int l = 1; l < levels; ++l) {
    const cv::Mat& src = pyramid.back();
    cv::Mat dst(src.rows / 2, src.cols / 2, CV_32FC1, cv::Scalar(0));
#pragma omp parallel for schedule(static)
    for (int v = 0; v < dst.rows; ++v)
      for (int u = 0; u < dst.cols; ++u) {
        float ref = 0, sum = 0;
        int n = 0;
        for (int k = 0; k < 4; ++k) {
          const float z = src.at<float>(2 * v + k / 2, 2 * u + k % 2);
          if (!(z > 0)) continue;
          if (n == 0) ref = z;
          if (std::abs(z - ref) > 3 * sigma_c) continue;
          sum += z;
          ++n;
        }
        if (n) dst.at<float>(v, u) = sum / n;
      }
    pyramid.push_back(dst);
  }
  return pyramid;
}

}  // namespace marvis_tracking
