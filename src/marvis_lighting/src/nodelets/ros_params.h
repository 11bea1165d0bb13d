// ROS parameters -> the lighting library's config structs, one function per struct (as
// voxblox_ros's ros_params.h does): each reads its ~names (docs/nodes.md lists them) with the
// struct's own defaults and records every problem in `params` (marvis_msgs/node_params.h).
#pragma once

#include <marvis_msgs/node_params.h>

#include "marvis_lighting/face_lighting.hpp"
#include "marvis_lighting/probe_estimator.hpp"

#include <string>
#include <vector>

namespace marvis_lighting {

// The probe estimator: SH band limit, the camera's response, the ball (detected or fixed),
// the probe camera's intrinsics (a ball a few radii away is seen in perspective).
inline ProbeEstimatorParams readProbeEstimatorParams(marvis_msgs::NodeParams& params) {
  ProbeEstimatorParams p;
  params.read("w", p.w, p.w);
  params.read("gamma", p.gamma, p.gamma);
  params.read("response_curve", p.response_curve, p.response_curve);
  params.read("bracket_size", p.bracket_size, 0);
  params.read("smoothing", p.smoothing, p.smoothing);
  const std::string mapping = params.get("mapping", "mirror_ball");
  params.oneOf("mapping", mapping, {"mirror_ball", "angular_map"});
  if (mapping == "angular_map") p.mapping = ProbeMapping::kAngularMap;
  const double bx = params.get("ball_x", 0.0), by = params.get("ball_y", 0.0), br = params.get("ball_radius", 0.0);
  params.atLeast("ball_radius", br, 0);
  if (br > 0) p.fixed_ball = Circle{bx, by, br};
  PinholeCamera K;
  params.read("fx", K.fx, 0.0);
  params.read("fy", K.fy, K.fx);
  params.read("cx", K.cx, 0.0);
  params.read("cy", K.cy, 0.0);
  params.require((K.fx > 0) == (K.fy > 0) && K.fx >= 0 && K.fy >= 0,
                 "~fx and ~fy must both be positive (a perspective probe camera) or both 0 (orthographic)");
  if (K.valid()) p.camera = K;
  params.positive("w", p.w);
  params.positive("gamma", p.gamma);
  params.require(p.smoothing >= 0 && p.smoothing < 1,
                 "~smoothing must lie in [0, 1), not " + marvis_msgs::NodeParams::number(p.smoothing));
  return p;
}

// Lighting from the face: the colour image's encoding, the skin's albedo, the sampling.
inline FaceLightingParams readFaceLightingParams(marvis_msgs::NodeParams& params) {
  FaceLightingParams p;
  params.read("gamma", p.gamma, p.gamma);
  params.read("exposure", p.exposure, p.exposure);
  params.read("stride", p.stride, p.stride);
  const std::vector<double> albedo =
      params.get("albedo", std::vector<double>{p.albedo.x(), p.albedo.y(), p.albedo.z()});
  params.positive("gamma", p.gamma);
  params.positive("exposure", p.exposure);
  params.atLeast("stride", p.stride, 1);
  if (albedo.size() == 3 && albedo[0] > 0 && albedo[1] > 0 && albedo[2] > 0)
    p.albedo = Eigen::Vector3d(albedo[0], albedo[1], albedo[2]);
  else
    params.problem("~albedo must be three positive numbers [r, g, b]");
  return p;
}

}  // namespace marvis_lighting
