// Does the depth the camera saw agree with a posed model's surface? For each camera-facing
// surface sample that projects into a region: depth at its depth (supported), no depth or
// depth behind it (violated: the camera saw through the model), or depth in front of it
// (hidden: the head itself, a hand). No depth may instead count as unknown (missing): in the
// camera's whole image it says only that nothing came back (too near, dark, grazing). A pose that explains the live
// points but puts model surface where the camera saw nothing, or saw through, has little support. Used by the head-pose
// estimator to rank candidate poses and by the tracker to refuse a wrong fit.
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstddef>
#include <vector>

namespace marvis_tracking {

struct ModelSupport {
  int supported = 0, violated = 0, hidden = 0, missing = 0;
  // supported / (supported + violated), hidden samples counted as supported when asked (a
  // hand explains them); 0 with fewer than min_samples counted.
  float ratio(bool hidden_as_supported = false, int min_samples = 1) const {
    const int good = supported + (hidden_as_supported ? hidden : 0), n = good + violated;
    return n >= min_samples && n > 0 ? float(good) / float(n) : 0.f;
  }
};

struct ModelSupportParams {
  float tolerance = 0.015f;      // metres between sample and depth that still count as seen there
  float min_z = 0.f;             // samples nearer than this are skipped
  float min_cos = 0.f;           // ... and those facing the camera less than this (grazing; 0: any facing it)
  std::size_t stride = 1;        // every stride-th sample
  bool missing_violates = true;  // no depth at a sample counts against it (else: missing)
};

// project(p) -> cv::Point (pixel of camera-frame p), depth_at(u, v) -> metres (0 or NaN: none).
template <class Project, class DepthAt>
ModelSupport countModelSupport(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                               const Eigen::Isometry3f& camera_from_model, const cv::Rect& roi,
                               const ModelSupportParams& params, Project project, DepthAt depth_at) {
  ModelSupport s;
  const float tol = params.tolerance;
  for (std::size_t i = 0; i < points.size(); i += params.stride) {
    const Eigen::Vector3f p = camera_from_model * points[i];
    if (p.z() <= params.min_z || (camera_from_model.linear() * normals[i]).dot(-p.normalized()) < params.min_cos)
      continue;
    const cv::Point px = project(p);
    if (!roi.contains(px)) continue;
    const float z = depth_at(px.x, px.y);
    if (!(z > 0) && !params.missing_violates)
      ++s.missing;
    else if (!(z > 0) || z > p.z() + tol)
      ++s.violated;
    else if (z > p.z() - tol)
      ++s.supported;
    else
      ++s.hidden;
  }
  return s;
}

}  // namespace marvis_tracking
