// The outer skin of a medical volume as oriented points, for registering the volume to the
// patient's reference model (registration.hpp): every crossing of the iso-value along a grid
// edge (exact for the trilinear interpolant, which is linear along edges) whose air side is
// connected to the outside of the head. Air cavities (sinuses, airways, the inside of the
// skull on an MRI) are left out: the outside is flood-filled from the grid's border through
// air that lies at least `closing_voxels` from tissue, which a nostril or an ear canal is too
// narrow to pass, and then grown back by the same distance. Where tissue touches the grid's
// border (a head cut by the scanner's field of view) no cap is made: the real head goes on.
#pragma once

#include "marvis_render/volume.hpp"

#include <Eigen/Core>

#include <vector>

namespace marvis_render {

// Points with unit outward normals, metres, in the frame they are named for.
struct OrientedPoints {
  std::vector<Eigen::Vector3f> points, normals;
  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
};

struct SkinSurfaceParams {
  float iso_value = 0;       // volume units; air below, tissue above
  int closing_voxels = 2;    // narrowest passage (in voxels, each side) through which the outside air flows
  float min_spacing_mm = 0;  // > 0: at most one point per cube of this size (the first found)
};

// The skin in the volume's physical frame (LPS) in metres. Throws std::invalid_argument for a
// volume smaller than 2 voxels along an axis or a non-finite iso-value; the result is empty
// when no air around the head meets tissue at the iso-value (e.g. an iso-value above every voxel).
OrientedPoints extractSkinSurface(const Volume& volume, const SkinSurfaceParams& params);

// An even subset: at most one point per cube of `cell` metres (the first that falls in it).
OrientedPoints voxelSubsample(const OrientedPoints& in, float cell);

}  // namespace marvis_render
