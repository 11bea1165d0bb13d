// The frozen reference model seen from a camera without ray casting: once reconstruction
// has ended the model no longer changes, so its surface points (the marching-cubes vertices,
// about one per surface voxel, i.e. about a pixel apart at working distance) are extracted
// once and each frame only projects them. Every front-facing point is splatted into the 2 x 2
// pixels around its image position with a depth test; a pixel takes the nearest point's
// vertex and normal. For point-to-plane ICP a point a pixel off the pixel's own ray changes
// the residual by microns (the surface's curvature over a millimetre).
#pragma once

#include "marvis_tracking/tsdf_volume.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace marvis_tracking {

// points and outward normals in the model frame; the view in the camera frame, like
// TsdfVolume::rayCast: NaN vertices and normals and 0 depth where no point lands. Only
// pixels inside `window` are written when it is not empty.
ModelView splatSurface(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                       const PinholeCameraf& K, const Eigen::Isometry3f& camera_from_model, float z_min, float z_max,
                       const cv::Rect& window = cv::Rect());
// The same into `view`, reusing its maps when they have the intrinsics' size.
void splatSurface(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                  const PinholeCameraf& K, const Eigen::Isometry3f& camera_from_model, float z_min, float z_max,
                  const cv::Rect& window, ModelView& view);

}  // namespace marvis_tracking
