#include "marvis_tracking/depth_preprocessing.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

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

// exp(-a) for a >= 0 from a table, linear in between (relative error < 2e-6); 0 beyond a = 16,
// where the weight is 1e-7 of the centre's. The range weight's expf, 49 a pixel, was half the
// filter's time.
class NegExpTable {
 public:
  NegExpTable() {
    for (int i = 0; i <= kSize; ++i) table_[i] = std::exp(-float(i) / kPerUnit);
  }
  float operator()(float a) const {
    const float x = a * kPerUnit;
    if (!(x < float(kSize))) return 0.f;
    const int i = int(x);
    return table_[i] + (x - float(i)) * (table_[i + 1] - table_[i]);
  }

 private:
  static constexpr int kPerUnit = 256, kSize = 16 * kPerUnit;
  float table_[kSize + 1];
};

cv::Mat bilateralFilterDepth(const cv::Mat& depth, const BilateralParams& p) {
  requireDepth(depth, "bilateralFilterDepth");
  static const NegExpTable neg_exp;
  cv::Mat out(depth.size(), CV_32FC1, cv::Scalar(0));
  const int r = p.radius, width = 2 * r + 1;
  // Spatial weights once per call: exp(-(du^2 + dv^2) / (2 sigma_d^2)).
  std::vector<float> spatial(std::size_t(width * width));
  for (int dv = -r; dv <= r; ++dv)
    for (int du = -r; du <= r; ++du)
      spatial[std::size_t((dv + r) * width + du + r)] =
          p.disk && du * du + dv * dv > r * r ? 0.f : std::exp(-(du * du + dv * dv) / (2 * p.sigma_d * p.sigma_d));
  const float inv_range = 1.0f / (2 * p.sigma_c * p.sigma_c);
#pragma omp parallel for schedule(static)
  for (int v = 0; v < depth.rows; ++v) {
    const float* centre_row = depth.ptr<float>(v);
    float* dst = out.ptr<float>(v);
    const int y0 = std::max(0, v - r), y1 = std::min(depth.rows - 1, v + r);
    for (int u = 0; u < depth.cols; ++u) {
      const float z = centre_row[u];
      if (!(z > 0)) continue;
      const int x0 = std::max(0, u - r), x1 = std::min(depth.cols - 1, u + r);
      float sum = 0, weight = 0;
      for (int y = y0; y <= y1; ++y) {
        const float* row = depth.ptr<float>(y);
        const float* w_row = spatial.data() + (y - v + r) * width + r;  // at du = 0
        for (int x = x0; x <= x1; ++x) {
          const float zn = row[x];
          if (!(zn > 0)) continue;
          const float w = w_row[x - u] * neg_exp((zn - z) * (zn - z) * inv_range);
          sum += w * zn;
          weight += w;
        }
      }
      dst[u] = sum / weight;
    }
  }
  return out;
}

void cutBeyond(cv::Mat& depth, float z_max) {
  requireDepth(depth, "cutBeyond");
  for (int v = 0; v < depth.rows; ++v) {
    float* row = depth.ptr<float>(v);
    for (int u = 0; u < depth.cols; ++u)
      if (!(row[u] <= z_max)) row[u] = 0;  // also clears NaN
  }
}

cv::Mat vertexMap(const cv::Mat& depth, const PinholeCameraf& K) {
  cv::Mat out;
  vertexMap(depth, K, out);
  return out;
}

void vertexMap(const cv::Mat& depth, const PinholeCameraf& K, cv::Mat& out) {
  requireDepth(depth, "vertexMap");
  out.create(depth.size(), CV_32FC3);
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    cv::Vec3f* dst = out.ptr<cv::Vec3f>(v);
    for (int u = 0; u < depth.cols; ++u) {
      const float z = d[u];
      dst[u] = z > 0 ? cv::Vec3f((u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, z) : cv::Vec3f(kNaN, kNaN, kNaN);
    }
  }
}

bool smallestEigenvector(const float c[6], float n[3]) {
  // Scaled to unit trace, so that the products below neither underflow nor depend on units.
  const float trace = c[0] + c[3] + c[5];
  if (!(trace > 0)) return false;
  const float s = 1.f / trace;
  const float xx = c[0] * s, xy = c[1] * s, xz = c[2] * s, yy = c[3] * s, yz = c[4] * s, zz = c[5] * s;
  // adj(C) = l1 l2 e0 e0' + l0 l2 e1 e1' + l0 l1 e2 e2', where a surface patch has l0 << l1 <= l2.
  float m[6] = {yy * zz - yz * yz, xz * yz - xy * zz, xy * yz - xz * yy,
                xx * zz - xz * xz, xy * xz - xx * yz, xx * yy - xy * xy};  // 00 01 02 11 12 22
  if (!(std::max({m[0], m[3], m[5]}) > 1e-6f)) return false;               // collinear points: l1 ~ 0 too
  // Squared four times (adj^16, rescaled to unit trace each time): e1 and e2 shrink against
  // e0 by (l0 / l1)^16, 1.5e-5 even where l0 is half of l1. Fixed work, no branches.
  for (int k = 0; k < 4; ++k) {
    const float a = m[0], b = m[1], c2 = m[2], d = m[3], e = m[4], f = m[5];
    const float q[6] = {a * a + b * b + c2 * c2, a * b + b * d + c2 * e, a * c2 + b * e + c2 * f,
                        b * b + d * d + e * e,   b * c2 + d * e + e * f, c2 * c2 + e * e + f * f};
    const float inv = 1.f / (q[0] + q[3] + q[5]);
    for (int i = 0; i < 6; ++i) m[i] = q[i] * inv;
  }
  // Now ~ e0 e0': its column with the largest diagonal is e0, scaled.
  float x, y, z;
  if (m[0] >= m[3] && m[0] >= m[5]) {
    x = m[0], y = m[1], z = m[2];
  } else if (m[3] >= m[5]) {
    x = m[1], y = m[3], z = m[4];
  } else {
    x = m[2], y = m[4], z = m[5];
  }
  const float inv = 1.f / std::sqrt(x * x + y * y + z * z);
  n[0] = x * inv, n[1] = y * inv, n[2] = z * inv;
  return std::isfinite(n[0] + n[1] + n[2]);
}

cv::Mat normalMap(const cv::Mat& vertices, int radius, float max_distance) {
  cv::Mat out;
  normalMap(vertices, out, radius, max_distance);
  return out;
}

void normalMap(const cv::Mat& vertices, cv::Mat& out, int radius, float max_distance) {
  if (vertices.type() != CV_32FC3) throw std::invalid_argument("normalMap: expected CV_32FC3 vertices");
  out.create(vertices.size(), CV_32FC3);
  out.setTo(cv::Scalar::all(kNaN));
  const float max_d2 = max_distance * max_distance;
#pragma omp parallel for schedule(dynamic, 8)
  for (int v = 0; v < vertices.rows; ++v) {
    const int y0 = std::max(0, v - radius), y1 = std::min(vertices.rows - 1, v + radius);
    const cv::Vec3f* centre_row = vertices.ptr<cv::Vec3f>(v);
    cv::Vec3f* out_row = out.ptr<cv::Vec3f>(v);
    for (int u = 0; u < vertices.cols; ++u) {
      const cv::Vec3f& c = centre_row[u];
      if (std::isnan(c[2])) continue;
      // Mean and covariance of the neighbours, about the centre vertex (offsets of at most
      // max_distance, so float keeps the covariance to ~1e-12 m^2); symmetric: six sums.
      float sx = 0, sy = 0, sz = 0, xx = 0, xy = 0, xz = 0, yy = 0, yz = 0, zz = 0;
      int n = 0;
      const int x0 = std::max(0, u - radius), x1 = std::min(vertices.cols - 1, u + radius);
      for (int y = y0; y <= y1; ++y) {
        const cv::Vec3f* row = vertices.ptr<cv::Vec3f>(y);
        for (int x = x0; x <= x1; ++x) {
          const cv::Vec3f& q = row[x];
          const float dx = q[0] - c[0], dy = q[1] - c[1], dz = q[2] - c[2];
          // NaN fails the test too.
          if (!(dx * dx + dy * dy + dz * dz <= max_d2)) continue;
          sx += dx;
          sy += dy;
          sz += dz;
          xx += dx * dx;
          xy += dx * dy;
          xz += dx * dz;
          yy += dy * dy;
          yz += dy * dz;
          zz += dz * dz;
          ++n;
        }
      }
      if (n < 5) continue;
      const float inv = 1.f / float(n), mx = sx * inv, my = sy * inv, mz = sz * inv;
      const float cov[6] = {xx * inv - mx * mx, xy * inv - mx * my, xz * inv - mx * mz,
                            yy * inv - my * my, yz * inv - my * mz, zz * inv - mz * mz};
      float normal[3];
      if (!smallestEigenvector(cov, normal)) continue;
      if (normal[0] * c[0] + normal[1] * c[1] + normal[2] * c[2] > 0)  // face the camera
        normal[0] = -normal[0], normal[1] = -normal[1], normal[2] = -normal[2];
      out_row[u] = cv::Vec3f(normal[0], normal[1], normal[2]);
    }
  }
}

std::vector<cv::Mat> depthPyramid(const cv::Mat& depth, int levels, float sigma_c) {
  requireDepth(depth, "depthPyramid");
  std::vector<cv::Mat> pyramid{depth};
  for (int l = 1; l < levels; ++l) {
    const cv::Mat& src = pyramid.back();
    cv::Mat dst(src.rows / 2, src.cols / 2, CV_32FC1, cv::Scalar(0));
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
