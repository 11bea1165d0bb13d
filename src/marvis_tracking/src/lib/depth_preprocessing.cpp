#include "marvis_tracking/depth_preprocessing.hpp"

#include <Eigen/Eigenvalues>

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

cv::Mat bilateralFilterDepth(const cv::Mat& depth, const BilateralParams& p) {
  requireDepth(depth, "bilateralFilterDepth");
  cv::Mat out(depth.size(), CV_32FC1, cv::Scalar(0));
  const int r = p.radius;
  // Spatial weights once per call: exp(-(du^2 + dv^2) / (2 sigma_d^2)).
  std::vector<float> spatial((2 * r + 1) * (2 * r + 1));
  for (int dv = -r; dv <= r; ++dv)
    for (int du = -r; du <= r; ++du)
      spatial[(dv + r) * (2 * r + 1) + du + r] =
          p.disk && du * du + dv * dv > r * r ? 0.f : std::exp(-(du * du + dv * dv) / (2 * p.sigma_d * p.sigma_d));
  const float inv_range = 1.0f / (2 * p.sigma_c * p.sigma_c);
#pragma omp parallel for schedule(static)
  for (int v = 0; v < depth.rows; ++v) {
    float* dst = out.ptr<float>(v);
    for (int u = 0; u < depth.cols; ++u) {
      const float z = depth.at<float>(v, u);
      if (!(z > 0)) continue;
      float sum = 0, weight = 0;
      for (int dv = -r; dv <= r; ++dv) {
        const int y = v + dv;
        if (y < 0 || y >= depth.rows) continue;
        const float* row = depth.ptr<float>(y);
        for (int du = -r; du <= r; ++du) {
          const int x = u + du;
          if (x < 0 || x >= depth.cols) continue;
          const float zn = row[x];
          if (!(zn > 0)) continue;
          const float w = spatial[(dv + r) * (2 * r + 1) + du + r] * std::exp(-(zn - z) * (zn - z) * inv_range);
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
  requireDepth(depth, "vertexMap");
  cv::Mat out(depth.size(), CV_32FC3);
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    cv::Vec3f* dst = out.ptr<cv::Vec3f>(v);
    for (int u = 0; u < depth.cols; ++u) {
      const float z = d[u];
      dst[u] = z > 0 ? cv::Vec3f((u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, z) : cv::Vec3f(kNaN, kNaN, kNaN);
    }
  }
  return out;
}

cv::Mat normalMap(const cv::Mat& vertices, int radius, float max_distance) {
  if (vertices.type() != CV_32FC3) throw std::invalid_argument("normalMap: expected CV_32FC3 vertices");
  cv::Mat out(vertices.size(), CV_32FC3, cv::Scalar::all(kNaN));
  const float max_d2 = max_distance * max_distance;
#pragma omp parallel for schedule(dynamic, 8)
  for (int v = 0; v < vertices.rows; ++v) {
    const int y0 = std::max(0, v - radius), y1 = std::min(vertices.rows - 1, v + radius);
    const cv::Vec3f* centre_row = vertices.ptr<cv::Vec3f>(v);
    cv::Vec3f* out_row = out.ptr<cv::Vec3f>(v);
    for (int u = 0; u < vertices.cols; ++u) {
      const cv::Vec3f& c = centre_row[u];
      if (std::isnan(c[2])) continue;
      // Mean and covariance of the neighbours, about the centre vertex for accuracy; the
      // covariance is symmetric: six sums.
      double sx = 0, sy = 0, sz = 0, xx = 0, xy = 0, xz = 0, yy = 0, yz = 0, zz = 0;
      int n = 0;
      const int x0 = std::max(0, u - radius), x1 = std::min(vertices.cols - 1, u + radius);
      for (int y = y0; y <= y1; ++y) {
        const cv::Vec3f* row = vertices.ptr<cv::Vec3f>(y);
        for (int x = x0; x <= x1; ++x) {
          const cv::Vec3f& q = row[x];
          if (std::isnan(q[2])) continue;
          const double dx = q[0] - c[0], dy = q[1] - c[1], dz = q[2] - c[2];
          if (dx * dx + dy * dy + dz * dz > max_d2) continue;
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
      const double inv = 1.0 / n, mx = sx * inv, my = sy * inv, mz = sz * inv;
      Eigen::Matrix3d cov;
      cov(0, 0) = xx * inv - mx * mx;
      cov(1, 1) = yy * inv - my * my;
      cov(2, 2) = zz * inv - mz * mz;
      cov(0, 1) = cov(1, 0) = xy * inv - mx * my;
      cov(0, 2) = cov(2, 0) = xz * inv - mx * mz;
      cov(1, 2) = cov(2, 1) = yz * inv - my * mz;
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
      eig.computeDirect(cov);  // closed form for 3x3: several times faster than the iterative solver
      Eigen::Vector3d normal = eig.eigenvectors().col(0);                       // smallest eigenvalue first
      if (normal.dot(Eigen::Vector3d(c[0], c[1], c[2])) > 0) normal = -normal;  // face the camera
      out_row[u] = cv::Vec3f(float(normal.x()), float(normal.y()), float(normal.z()));
    }
  }
  return out;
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
