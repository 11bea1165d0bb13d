// Reading medical volumes: MetaImage (.mhd + raw, .mha) and NIfTI-1 (.nii, .nii.gz).
// Errors (missing, truncated, corrupt, unsupported or absurdly large files) throw
// VolumeReadError with a message naming the file and the problem; nothing is printed.
#pragma once

#include "marvis_render/volume.hpp"

#include <stdexcept>
#include <string>

namespace marvis_render {

class VolumeReadError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Largest volume accepted, in voxels (a guard against corrupt headers).
constexpr std::size_t kMaxVoxels = std::size_t(1) << 30;

// Chooses the reader from the file name's extension.
Volume readVolume(const std::string& path);

Volume readMetaImage(const std::string& path);
Volume readNifti(const std::string& path);

}  // namespace marvis_render
