// A scalar medical volume on a regular grid, with its placement in physical patient
// coordinates (millimetres): physical = origin + direction * diag(spacing) * index.
// Index (i, j, k) addresses voxel centres; data is stored x fastest (i, then j, then k).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstddef>
#include <string>
#include <vector>

namespace marvis_render {

struct Volume {
  Eigen::Vector3i size = Eigen::Vector3i::Zero();           // voxels along i, j, k
  Eigen::Vector3d spacing = Eigen::Vector3d::Ones();        // mm between voxel centres
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();         // physical position of voxel (0,0,0), mm
  Eigen::Matrix3d direction = Eigen::Matrix3d::Identity();  // columns: index axes in physical space
  std::vector<float> data;                                  // size.prod() samples
  std::string description;                                  // file name and format, never patient data

  std::size_t voxelCount() const { return static_cast<std::size_t>(size.x()) * size.y() * size.z(); }
  bool empty() const { return data.empty(); }

  float at(int i, int j, int k) const { return data[(static_cast<std::size_t>(k) * size.y() + j) * size.x() + i]; }
  float& at(int i, int j, int k) { return data[(static_cast<std::size_t>(k) * size.y() + j) * size.x() + i]; }

  // 4x4 affine map from continuous index coordinates to physical mm.
  Eigen::Affine3d indexToPhysical() const;

  // Trilinear interpolation at a continuous index position, clamped to the grid.
  float sample(const Eigen::Vector3d& index) const;
};

// A box of the index grid, [lo, hi] as fractions of each index axis (the renderer's clipping
// box; 0 and 1 are the first and last voxel centres), in the volume's frame in metres
// (physical / 1000): centre, right-handed unit axes (columns) and half edge lengths. Exact for
// orthogonal index axes (a scanner's grid); a sheared grid gets the nearest rotation.
struct PhysicalBox {
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero(), half_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
};
PhysicalBox physicalBox(const Volume& volume, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);

}  // namespace marvis_render
