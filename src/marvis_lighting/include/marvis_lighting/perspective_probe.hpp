// SH tables for a mirror ball seen by a real (pinhole) camera at a finite distance. A ball of
// radius R at distance D fills a cone of half-angle alpha = asin(R / D): the rim reflects
// directions pi - alpha from the view axis, not pi, a blind cone of half-angle alpha behind
// the ball is never seen, and the solid angle per image area grows without bound towards
// the rim (orthographic: uniform, 4 dA). With D / R = 9 (5 cm at 0.45 m) the orthographic
// tables are wrong by several per cent in every coefficient; these follow the camera's rays.
#pragma once
#include "marvis_msgs/pinhole_camera.h"
#include "marvis_lighting/ball_detector.hpp"
#include "marvis_lighting/light_probe.hpp"

#include <Eigen/Core>

namespace marvis_lighting {

using marvis::PinholeCamera;  // the one camera model (marvis_msgs/pinhole_camera.h)

// The ball's cone (unit axis towards its centre, camera frame, and sin(alpha)) whose image,
// fitted with a circle as the detector does, is `ball`.
struct BallCone {
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  double sin_alpha = 0;
};
BallCone coneOfCircle(const PinholeCamera& K, const Circle& ball);
// The circle a least-squares fit to the cone's image outline gives.
Circle circleOfCone(const PinholeCamera& K, const BallCone& cone);

// Direction (camera frame) the camera ray `ray` (unit) sees on the ball, and whether the ray
// hits it; a ray that misses gets the rim's direction nearest to it.
bool reflectedOnCone(const BallCone& cone, const Eigen::Vector3d& ray, Eigen::Vector3d& dir);

// The table for the w x w crop of `ball` (cropBall's pixel convention) in an image of a
// camera with intrinsics K: every crop sub-cell's solid angle is that of the spherical
// quadrilateral its corners reflect; the blind cone behind the ball is given the radiance
// of the rim next to it.
ProbeTable makePerspectiveProbeTable(int w, const PinholeCamera& K, const Circle& ball);

}  // namespace marvis_lighting
