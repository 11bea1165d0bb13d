// Analytic scenes for the fusion and ICP tests: depth maps ray cast exactly (sphere
// tracing of a signed distance function) from a pinhole camera.
#pragma once

#include "marvis_tracking/depth_preprocessing.hpp"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cmath>
#include <functional>

namespace marvis_tracking::test {

using Sdf = std::function<float(const Eigen::Vector3f&)>;  // model frame, metres, + outside

inline Sdf sphere(const Eigen::Vector3f& centre, float radius) {
  return [=](const Eigen::Vector3f& p) { return (p - centre).norm() - radius; };
}

// A head-like body: an ellipsoid (x anterior, z up) with a nose and a brow, so that every
// rotation is determined. Distances are approximate away from the surface (Lipschitz <= 1.2).
inline Sdf headLike() {
  return [](const Eigen::Vector3f& p) {
    const Eigen::Vector3f radii(0.095f, 0.075f, 0.11f);
    const Eigen::Vector3f q = p.cwiseQuotient(radii);
    const float k = q.norm();
    const float ellipsoid = (k - 1.f) * radii.minCoeff();
    const float nose = (p - Eigen::Vector3f(0.095f, 0.f, -0.01f)).norm() - 0.022f;
    const float brow = (p - Eigen::Vector3f(0.07f, 0.035f, 0.045f)).norm() - 0.03f;
    return std::min(ellipsoid, std::min(nose, brow));
  };
}

// Depth z (metres, 0 = miss) of the scene seen at camera_from_model.
inline cv::Mat renderDepth(const Sdf& sdf, const PinholeCameraf& K, const Eigen::Isometry3f& camera_from_model,
                           float z_max = 1.5f) {
  cv::Mat depth(K.height, K.width, CV_32FC1, cv::Scalar(0));
  const Eigen::Isometry3f model_from_camera = camera_from_model.inverse();
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const Eigen::Vector3f ray((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.f);
      const Eigen::Vector3f dir = ray.normalized();
      float t = 0.05f;
      for (int i = 0; i < 200 && t < z_max * ray.norm(); ++i) {
        const float d = sdf(model_from_camera * (dir * t));
        if (d < 1e-6f) {
          depth.at<float>(v, u) = t / ray.norm();
          break;
        }
        t += 0.8f * d;
      }
    }
  return depth;
}

inline Eigen::Isometry3f pose(float rx_deg, float ry_deg, float rz_deg, const Eigen::Vector3f& t) {
  const float d = float(M_PI) / 180.f;
  Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
  T.linear() = (Eigen::AngleAxisf(rz_deg * d, Eigen::Vector3f::UnitZ()) *
                Eigen::AngleAxisf(ry_deg * d, Eigen::Vector3f::UnitY()) *
                Eigen::AngleAxisf(rx_deg * d, Eigen::Vector3f::UnitX()))
                   .toRotationMatrix();
  T.translation() = t;
  return T;
}

inline float rotationErrorDeg(const Eigen::Isometry3f& a, const Eigen::Isometry3f& b) {
  return Eigen::AngleAxisf(a.linear().transpose() * b.linear()).angle() * 180.f / float(M_PI);
}

}  // namespace marvis_tracking::test
