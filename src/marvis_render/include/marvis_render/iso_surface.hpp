// Exact ray intersection with the iso-surface of a trilinearly interpolated volume.
// Along a ray the trilinear interpolant inside one cell is a cubic polynomial in the ray
// parameter; its first root is isolated between the cubic's extrema and then bisected to
// machine precision (Marmitt et al. 2004). Cells are visited with a 3-D DDA, and blocks of
// cells whose value range does not contain the iso-value are skipped whole.
#pragma once

#include "marvis_render/volume.hpp"

#include <vector>

namespace marvis_render {

class IsoSurface {
 public:
  // The volume must outlive this object; it needs at least 2 voxels along each axis.
  IsoSurface(const Volume& volume, float iso_value, int block_cells = 8);

  // First crossing of the iso-value along p(t) = origin + t * dir (continuous index
  // coordinates) with t in [t_min, t_max]. Returns false when there is none.
  bool intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min, double t_max,
                 double& t_hit) const;

  // Gradient of the trilinear interpolant (per index unit) at a continuous index position.
  Eigen::Vector3d gradient(const Eigen::Vector3d& index) const;

  float isoValue() const { return iso_; }
  const Volume& volume() const { return volume_; }

 private:
  struct Range {
    float min, max;
  };
  bool intersectCells(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t0, double t1,
                      double& t_hit) const;
  bool intersectCell(const Eigen::Vector3i& cell, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t0,
                     double t1, double& t_hit) const;

  const Volume& volume_;
  float iso_;
  int block_;
  Eigen::Vector3i blocks_;
  std::vector<Range> block_range_;
};

// Roots of a cubic a t^3 + b t^2 + c t + d: the first root in [t0, t1], if any.
bool firstCubicRoot(double a, double b, double c, double d, double t0, double t1, double& root);

}  // namespace marvis_render
