#include "marvis_render/render_setup.hpp"

#include <algorithm>
#include <fstream>
#include <stdexcept>

namespace marvis_render {

const std::vector<std::string>& modeNames() {
  static const std::vector<std::string> names{"dvr", "mip", "iso", "preint", "lit", "preint_lit", "cpvr"};
  return names;
}

void applyModeName(const std::string& name, RenderOptions& o) {
  o.pre_integrated = name == "preint" || name == "preint_lit";
  o.lighting = name == "lit" || name == "preint_lit";
  if (name == "dvr" || name == "preint" || name == "lit" || name == "preint_lit")
    o.mode = RenderMode::Dvr;
  else if (name == "mip")
    o.mode = RenderMode::Mip;
  else if (name == "iso")
    o.mode = RenderMode::IsoSurface;
  else if (name == "cpvr")
    o.mode = RenderMode::ContextPreserving;
  else
    throw std::invalid_argument("unknown mode '" + name + "' (dvr, mip, iso, preint, lit, preint_lit, cpvr)");
}

Eigen::Vector3d axisFromName(const std::string& name) {
  if (name.size() != 2 || (name[0] != '+' && name[0] != '-') || name[1] < 'x' || name[1] > 'z')
    throw std::invalid_argument("axis must be +x, -x, +y, -y, +z or -z, not '" + name + "'");
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  a[name[1] - 'x'] = name[0] == '+' ? 1 : -1;
  return a;
}

Eigen::Isometry3d cameraFromVolume(const Volume& v, const HeadView& view) {
  const Eigen::Vector3d up = view.superior.normalized();
  const Eigen::Vector3d front = (view.anterior - view.anterior.dot(up) * up).normalized();
  // Camera axes in the volume frame: z looks at the face (against anterior), y down.
  Eigen::Vector3d z = -front, y = -up;
  const Eigen::Vector3d left = y.cross(z);  // image right = the patient's left, facing them
  const Eigen::AngleAxisd turn(view.yaw_deg * M_PI / 180, up);
  const Eigen::AngleAxisd tilt(view.pitch_deg * M_PI / 180, left.normalized());
  const Eigen::Matrix3d rot = (turn * tilt).toRotationMatrix();
  z = rot * z;
  y = rot * y;
  Eigen::Matrix3d camera_from_volume_rot;
  camera_from_volume_rot.row(0) = y.cross(z).transpose();
  camera_from_volume_rot.row(1) = y.transpose();
  camera_from_volume_rot.row(2) = z.transpose();
  const Eigen::Vector3d centre_mm = v.indexToPhysical() * (0.5 * (v.size.cast<double>() - Eigen::Vector3d::Ones()));
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = camera_from_volume_rot;
  t.translation() = -camera_from_volume_rot * centre_mm * 1e-3 + Eigen::Vector3d(0, 0, view.distance_m);
  return t;
}

std::string presetFile(const std::string& dir, const std::string& name) {
  if (std::ifstream(name).good() && name.find('/') != std::string::npos) return name;
  return dir + "/" + name + ".tf";
}

std::string defaultPreset(const Volume& volume) {
  return volume.description.find("Nifti") != std::string::npos ? "mr_skin" : "ct_skin";
}

float presetIsoValue(const std::string& presets_dir, const std::string& name, const Volume& volume) {
  const std::string preset = name.empty() ? defaultPreset(volume) : name;
  const TransferFunction tf = readTransferFunction(presetFile(presets_dir, preset));
  if (!tf.has_iso) throw TransferFunctionError("transfer function " + preset + " has no iso-value");
  if (volume.data.empty()) return float(tf.iso);
  const auto [lo, hi] = std::minmax_element(volume.data.begin(), volume.data.end());
  return float(tf.absolute(*lo, *hi).iso);
}

Volume resampled(const Volume& v, const Eigen::Vector3i& size) {
  Volume out;
  out.size = size;
  out.direction = v.direction;
  out.origin = v.origin;
  for (int a = 0; a < 3; ++a) out.spacing[a] = v.spacing[a] * (v.size[a] - 1) / std::max(1, size[a] - 1);
  out.description = v.description + " resampled";
  out.data.resize(out.voxelCount());
  for (int k = 0; k < size.z(); ++k)
    for (int j = 0; j < size.y(); ++j)
      for (int i = 0; i < size.x(); ++i) {
        const Eigen::Vector3d index(i * out.spacing.x() / v.spacing.x(), j * out.spacing.y() / v.spacing.y(),
                                    k * out.spacing.z() / v.spacing.z());
        out.at(i, j, k) = v.sample(index);
      }
  return out;
}

}  // namespace marvis_render
