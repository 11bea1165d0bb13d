// What the offline tool, the benchmark and the nodelet share: named modes, a view of the
// head from a direction, presets on disk, resampling.
#pragma once

#include "marvis_render/ray_caster.hpp"

#include <string>
#include <vector>

namespace marvis_render {

// dvr, mip, iso, preint (DVR + pre-integrated TF), lit (DVR + local illumination),
// preint_lit (both), cpvr (context-preserving). Throws std::invalid_argument otherwise.
void applyModeName(const std::string& name, RenderOptions& options);
const std::vector<std::string>& modeNames();

// The camera looking at the volume's centre from `distance_m` in front of the face, the
// patient's superior direction up in the image, then turned by yaw (about superior) and
// pitch (about the patient's left). anterior / superior are physical (LPS) directions.
struct HeadView {
  Eigen::Vector3d anterior{0, -1, 0};
  Eigen::Vector3d superior{0, 0, 1};
  double yaw_deg = 0, pitch_deg = 0;
  double distance_m = 0.45;
};
Eigen::Isometry3d cameraFromVolume(const Volume& volume, const HeadView& view);

// Parses "+x", "-y", ... into a unit vector; throws std::invalid_argument.
Eigen::Vector3d axisFromName(const std::string& name);

// <dir>/<name>.tf, or `name` itself when it names a file.
std::string presetFile(const std::string& dir, const std::string& name);

// The skin preset for a volume: mr_skin for an MRI (NIfTI), ct_skin otherwise.
std::string defaultPreset(const Volume& volume);
// The iso-value (volume units) that preset `name` (or defaultPreset when empty) gives this
// volume. Throws TransferFunctionError when the file cannot be read or has no iso-value.
float presetIsoValue(const std::string& presets_dir, const std::string& name, const Volume& volume);

// The same physical box sampled on a grid of `size` voxels (trilinear).
Volume resampled(const Volume& volume, const Eigen::Vector3i& size);

}  // namespace marvis_render
