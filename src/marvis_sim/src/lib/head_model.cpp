#include "marvis_sim/head_model.hpp"

#include <limits>
#include <sstream>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace marvis_sim {

Eigen::Vector3d parseAxis(const std::string& axis) {
  std::string a = axis;
  double sign = 1.0;
  if (!a.empty() && (a[0] == '+' || a[0] == '-')) {
    sign = a[0] == '-' ? -1.0 : 1.0;
    a = a.substr(1);
  }
  if (a == "x") return sign * Eigen::Vector3d::UnitX();
  if (a == "y") return sign * Eigen::Vector3d::UnitY();
  if (a == "z") return sign * Eigen::Vector3d::UnitZ();
  throw std::invalid_argument("bad axis '" + axis + "' (expected one of +x -x +y -y +z -z)");
}

namespace {

// Bounding box (physical mm) of voxels above the iso-value whose six neighbours are above
// it too: a one-voxel erosion that ignores isolated noise outside the head.
Eigen::AlignedBox3d skinBox(const marvis_render::Volume& v, float iso) {
  Eigen::AlignedBox3d box;
  const Eigen::Affine3d to_phys = v.indexToPhysical();
  for (int k = 1; k + 1 < v.size.z(); ++k)
    for (int j = 1; j + 1 < v.size.y(); ++j)
      for (int i = 1; i + 1 < v.size.x(); ++i) {
        if (v.at(i, j, k) <= iso) continue;
        if (v.at(i - 1, j, k) <= iso || v.at(i + 1, j, k) <= iso || v.at(i, j - 1, k) <= iso ||
            v.at(i, j + 1, k) <= iso || v.at(i, j, k - 1) <= iso || v.at(i, j, k + 1) <= iso)
          continue;
        box.extend(to_phys * Eigen::Vector3d(i, j, k));
      }
  if (box.isEmpty()) throw std::runtime_error("head model: no voxel above the iso-value");
  return box;
}

// The same volume with one voxel of its lowest value (air) around it, so that a skin cut by
// the scanner's field of view is closed by a cap instead of being open.
marvis_render::Volume padWithAir(const marvis_render::Volume& v) {
  marvis_render::Volume out = v;
  out.size = v.size.array() + 2;
  out.origin = v.origin - v.direction * v.spacing;
  const float air = *std::min_element(v.data.begin(), v.data.end());
  out.data.assign(out.voxelCount(), air);
  for (int k = 0; k < v.size.z(); ++k)
    for (int j = 0; j < v.size.y(); ++j)
      for (int i = 0; i < v.size.x(); ++i) out.at(i + 1, j + 1, k + 1) = v.at(i, j, k);
  return out;
}

// Continues the volume below its inferior end: each new slice is the last one, blurred in
// plane (so that the cut nose does not continue as a ridge) and sampled about its centre
// of mass with a growing scale, so that the cross-section narrows towards the chin.
marvis_render::Volume extendInferior(const marvis_render::Volume& v, const Eigen::Vector3d& superior, float iso,
                                     double length_mm, double taper = 0.3) {
  // The index axis that runs along the superior direction, and its sign.
  const Eigen::Vector3d along = v.direction.transpose() * superior;
  int axis = 0;
  along.cwiseAbs().maxCoeff(&axis);
  if (axis != 2) throw std::invalid_argument("head model: inferior extension needs axial slices (superior along k)");
  const bool inferior_at_start = along(axis) > 0;
  const int extra = int(std::ceil(length_mm / v.spacing.z()));
  marvis_render::Volume out = v;
  out.size.z() += extra;
  if (inferior_at_start) out.origin -= v.direction.col(2) * v.spacing.z() * extra;
  out.data.assign(out.voxelCount(), 0.0f);
  const int k_src = inferior_at_start ? 0 : v.size.z() - 1;
  cv::Mat last(v.size.y(), v.size.x(), CV_32FC1);
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double mass = 0;
  for (int j = 0; j < v.size.y(); ++j)
    for (int i = 0; i < v.size.x(); ++i) {
      last.at<float>(j, i) = v.at(i, j, k_src);
      if (v.at(i, j, k_src) > iso) {
        centre += Eigen::Vector2d(i, j);
        mass += 1;
      }
    }
  if (mass > 0) centre /= mass;
  const double mm_per_voxel = v.spacing.x();
  for (int k = 0; k < out.size.z(); ++k) {
    const int k_in = inferior_at_start ? k - extra : k;
    const int s = inferior_at_start ? extra - k : k - (v.size.z() - 1);  // slices beyond the end
    if (s <= 0) {
      for (int j = 0; j < v.size.y(); ++j)
        for (int i = 0; i < v.size.x(); ++i) out.at(i, j, k) = v.at(i, j, k_in);
      continue;
    }
    const double f = double(s) / extra;
    cv::Mat blurred;
    cv::GaussianBlur(last, blurred, cv::Size(), (2.0 + 10.0 * std::sqrt(f)) / mm_per_voxel);
    const double scale = 1.0 / (1.0 - taper * f);
    for (int j = 0; j < v.size.y(); ++j)
      for (int i = 0; i < v.size.x(); ++i) {
        const Eigen::Vector2d q = centre + scale * (Eigen::Vector2d(i, j) - centre);
        const int qi = std::clamp(int(std::lround(q.x())), 0, v.size.x() - 1);
        const int qj = std::clamp(int(std::lround(q.y())), 0, v.size.y() - 1);
        out.at(i, j, k) = blurred.at<float>(qj, qi);
      }
  }
  out.description = v.description + ", extended " + std::to_string(int(length_mm)) + " mm inferior";
  return out;
}

}  // namespace

HeadModel::HeadModel(marvis_render::Volume volume, float iso_value, const HeadAnatomy& anatomy)
    : volume_(padWithAir(anatomy.inferior_extension_mm > 0 ? extendInferior(volume, parseAxis(anatomy.superior),
                                                                            iso_value, anatomy.inferior_extension_mm)
                                                           : volume)) {
  iso_ = std::make_unique<marvis_render::IsoSurface>(volume_, iso_value);
  const Eigen::Vector3d anterior = parseAxis(anatomy.anterior);
  const Eigen::Vector3d superior = parseAxis(anatomy.superior);
  if (std::abs(anterior.dot(superior)) > 0.5)
    throw std::invalid_argument("head model: anterior and superior axes must differ");
  const Eigen::AlignedBox3d box_mm = skinBox(volume_, iso_value);
  // Rows of R_head_volume are the head axes written in volume coordinates.
  Eigen::Matrix3d R;
  R.row(0) = anterior.transpose();
  R.row(2) = superior.transpose();
  R.row(1) = superior.cross(anterior).transpose();
  head_from_volume_.linear() = R;
  head_from_volume_.translation() = -R * (box_mm.center() / 1000.0);

  Eigen::Affine3d mm_to_m = Eigen::Affine3d::Identity();
  mm_to_m.linear() *= 0.001;
  head_from_index_ = head_from_volume_ * mm_to_m * volume_.indexToPhysical();
  index_from_head_ = head_from_index_.inverse();
  // Gradients transform with the inverse transpose of the index -> head map.
  normal_to_head_ = head_from_index_.linear().inverse().transpose();
  const Eigen::Vector3d c = head_from_volume_ * (box_mm.center() / 1000.0);
  const Eigen::Vector3d half = R.cwiseAbs() * (box_mm.sizes() / 2000.0);
  skin_bounds_ = Eigen::AlignedBox3d(c - half, c + half);
}

bool HeadModel::intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min, double t_max,
                          double& t, Eigen::Vector3d& normal) const {
  const Eigen::Vector3d o = index_from_head_ * origin;
  const Eigen::Vector3d d = index_from_head_.linear() * dir;
  if (!iso_->intersect(o, d, t_min, t_max, t)) return false;
  // Inside the head the values exceed the iso-value, so the outward normal is -gradient.
  normal = -(normal_to_head_ * iso_->gradient(o + t * d));
  const double len = normal.norm();
  normal = len > 0 ? Eigen::Vector3d(normal / len) : Eigen::Vector3d(-dir.normalized());
  return true;
}

Eigen::Vector3d HeadModel::noseTip() const {
  const Eigen::AlignedBox3d& b = skin_bounds_;
  Eigen::Vector3d best(b.min().x(), 0, b.center().z());
  const double depth = b.sizes().x() + 0.1;
  for (double z = b.min().z(); z <= b.max().z(); z += 0.002)
    for (double y = -0.02; y <= 0.02; y += 0.002) {
      const Eigen::Vector3d o(b.max().x() + 0.05, y, z), d(-1, 0, 0);
      double t;
      Eigen::Vector3d n;
      if (intersect(o, d, 0.0, depth + 0.05, t, n) && o.x() - t > best.x()) best = o + t * d;
    }
  return best;
}

FaceCheck HeadModel::checkFace() const {
  FaceCheck c;
  const Eigen::Vector3d tip = noseTip();
  const Eigen::AlignedBox3d& b = skin_bounds_;
  c.below_nose_mm = 1000.0 * (tip.z() - b.min().z());
  c.nose_prominence_mm = std::numeric_limits<double>::infinity();
  for (double side : {-0.035, 0.035}) {
    const Eigen::Vector3d o(b.max().x() + 0.05, tip.y() + side, tip.z()), d(-1, 0, 0);
    double t;
    Eigen::Vector3d n;
    if (intersect(o, d, 0.0, b.sizes().x() + 0.1, t, n))
      c.nose_prominence_mm = std::min(c.nose_prominence_mm, 1000.0 * (tip.x() - (o.x() - t)));
  }
  std::ostringstream why;
  why.precision(3);
  if (c.nose_prominence_mm < kMinNoseProminenceMm)
    why << "the most anterior skin near the mid-sagittal plane stands only " << c.nose_prominence_mm
        << " mm in front of the skin 35 mm to either side (a nose: 15-40 mm)";
  else if (c.below_nose_mm < kMinBelowNoseMm)
    why << "the most anterior skin near the mid-sagittal plane lies " << c.below_nose_mm
        << " mm above the volume's inferior end (a nose has lips and a chin below it)";
  c.why = why.str();
  c.ok = c.why.empty();
  return c;
}

}  // namespace marvis_sim
