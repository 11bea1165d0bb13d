// Fuzz target: a NIfTI file through readVolume (fuzz_volume.hpp), named .nii.gz when it is
// gzip-compressed, as such files are.
#include "fuzz_volume.hpp"

MARVIS_FUZZ_TARGET {
  const bool gzip = size >= 2 && data[0] == 0x1f && data[1] == 0x8b;
  return marvis_render::fuzz::readVolumeFile(data, size, gzip ? ".nii.gz" : ".nii");
}
