// A volume file through the one reader (marvis_render::readVolume), as a node reads a file a
// hospital exported: it is read or refused with VolumeReadError, and what is read is a
// well-formed volume no larger than the limit.
#pragma once

#include <marvis_msgs/fuzz_target.h>

#include <cmath>

#include "marvis_render/volume_io.hpp"

namespace marvis_render::fuzz {

constexpr std::size_t kFuzzMaxVoxels = std::size_t(1) << 25;  // a header claiming more is refused

inline int readVolumeFile(const uint8_t* data, std::size_t size, const char* extension) {
  const marvis::fuzz::InputFile file(data, size, extension);
  VolumeReadOptions options;
  options.max_voxels = kFuzzMaxVoxels;
  options.isolated = false;  // the libraries' crashes are what is looked for, so in this process
  try {
    const Volume v = readVolume(file.path(), options);
    MARVIS_FUZZ_CHECK(v.size.minCoeff() > 0, "a read volume has voxels along every axis");
    MARVIS_FUZZ_CHECK(v.voxelCount() <= kFuzzMaxVoxels, "the voxel limit holds");
    MARVIS_FUZZ_CHECK(v.data.size() == v.voxelCount(), "one sample per voxel");
    MARVIS_FUZZ_CHECK(v.spacing.allFinite() && v.spacing.minCoeff() > 0, "positive finite spacing");
    MARVIS_FUZZ_CHECK(v.origin.allFinite() && v.direction.allFinite(), "finite geometry");
    MARVIS_FUZZ_CHECK(std::abs(v.direction.determinant()) > 1e-6, "independent index axes");
  } catch (const VolumeReadError&) {
  }
  return 0;
}

}  // namespace marvis_render::fuzz
