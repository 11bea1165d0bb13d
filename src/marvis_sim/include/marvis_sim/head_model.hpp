// A patient's head for the simulated sensor: the skin is the iso-surface of a real CT/MRI
// volume, placed in a head frame that follows REP 103 for bodies: origin at the centre of
// the skin's bounding box, x anterior (out of the face), y to the patient's left, z superior.
#pragma once

#include "marvis_render/iso_surface.hpp"
#include "marvis_render/volume.hpp"

#include <Eigen/Geometry>

#include <memory>
#include <string>

namespace marvis_sim {

// Where a volume's anatomy points, as signed physical (LPS) axes, e.g. "-y", "+z", and how
// far to continue a head that the scanner's field of view cut off below (e.g. at the nose):
// the last inferior slice is extruded downwards, tapering, as a jaw-and-chin proxy so that
// the camera sees a whole face as it would on the patient. 0 = no extension.
struct HeadAnatomy {
  std::string anterior = "-y";
  std::string superior = "+z";
  double inferior_extension_mm = 0;
};

Eigen::Vector3d parseAxis(const std::string& axis);  // "+x", "-y", "z" ...; throws on bad input

// A face in front: the nose tip (HeadModel::noseTip) stands out of the skin 35 mm to either
// side of it by 15-40 mm and has lips and a chin below it (or the jaw-and-chin proxy of a scan
// cut at the nose). A dome of scalp (a scan whose field of view cut the face off, such as
// Colin27's MNI box) or a head given the wrong axes fails one of the two.
constexpr double kMinNoseProminenceMm = 12.0;
constexpr double kMinBelowNoseMm = 20.0;
struct FaceCheck {
  bool ok = false;
  std::string why;  // what is missing, when !ok
  double nose_prominence_mm = 0, below_nose_mm = 0;
};

class HeadModel {
 public:
  HeadModel(marvis_render::Volume volume, float iso_value, const HeadAnatomy& anatomy);

  // Pose of the volume's physical frame (metres) in the head frame: T_head_volume.
  const Eigen::Isometry3d& headFromVolume() const { return head_from_volume_; }
  // Continuous voxel index -> head frame (metres).
  const Eigen::Affine3d& headFromIndex() const { return head_from_index_; }
  // Skin bounding box in the head frame (metres).
  const Eigen::AlignedBox3d& skinBounds() const { return skin_bounds_; }
  // The volume as ray cast: the input padded with one voxel of air on every side.
  const marvis_render::Volume& volume() const { return volume_; }
  float isoValue() const { return iso_->isoValue(); }

  // First skin point along origin + t * dir (head frame); t in [t_min, t_max] measures in
  // units of |dir|. Outward unit normal in the head frame.
  bool intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min, double t_max, double& t,
                 Eigen::Vector3d& normal) const;

  // Tip of the nose (the most anterior skin point near the mid-sagittal plane), head frame.
  Eigen::Vector3d noseTip() const;
  // Whether the volume shows a face in front, with the axes it was given (see FaceCheck).
  FaceCheck checkFace() const;

 private:
  marvis_render::Volume volume_;
  std::unique_ptr<marvis_render::IsoSurface> iso_;
  Eigen::Isometry3d head_from_volume_ = Eigen::Isometry3d::Identity();
  Eigen::Affine3d head_from_index_ = Eigen::Affine3d::Identity();
  Eigen::Affine3d index_from_head_ = Eigen::Affine3d::Identity();
  Eigen::Matrix3d normal_to_head_ = Eigen::Matrix3d::Identity();
  Eigen::AlignedBox3d skin_bounds_;
};

}  // namespace marvis_sim
