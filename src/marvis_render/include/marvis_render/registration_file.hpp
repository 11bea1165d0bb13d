// The registration saved next to the reference model, so that a restart loses nothing: the
// placement, how it was found, and a fingerprint of the model it belongs to (a new
// reconstruction has a new model frame, and an old placement would be wrong on it).
// A small text file, one `key: value` per line. Written to a temporary file and renamed, so a
// crash or a full disk leaves the previous file whole.
#pragma once

#include "marvis_render/registration.hpp"

#include <string>

namespace marvis_render {

struct ModelFingerprint {
  std::size_t points = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // metres, model frame
  static ModelFingerprint of(const OrientedPoints& model);
  // The same model: as many points, centroids within `tolerance` metres.
  bool matches(const ModelFingerprint& other, double tolerance = 1e-4) const;
};

struct SavedRegistration {
  Placement placement;
  std::string source = "automatic";  // automatic, coarse or user
  double rms_mm = 0, inlier_ratio = 0;
  ModelFingerprint model;
  std::string volume;  // the volume's file (a reminder, not checked)
};

// Throw std::runtime_error naming the file (and the line) on any problem; loading also
// refuses a placement that is not a rotation times a positive scale.
void saveRegistration(const std::string& path, const SavedRegistration& saved);
SavedRegistration loadRegistration(const std::string& path);

}  // namespace marvis_render
