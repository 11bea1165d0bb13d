// Reading medical volumes, the one reader that every node, tool, simulator and benchmark
// uses (so that their geometry cannot disagree): ITK's, for a DICOM series directory, NIfTI
// (.nii, .nii.gz), NRRD (.nrrd, .nhdr) and MetaImage (.mha, .mhd + raw). The result keeps
// ITK's physical frame, which is LPS in millimetres for every format (ITK converts NIfTI's
// RAS itself); CT values are in Hounsfield units (DICOM rescale slope and intercept
// applied). ITK stays inside volume_io.cpp and itk_reader.cpp: its headers are slow to
// compile and bundle their own Eigen.
//
// Errors (missing, truncated, corrupt, unsupported, absurdly large, a directory without a
// DICOM series, an unknown series UID) throw VolumeReadError naming the path and the
// problem; nothing is printed. No DICOM field other than the geometry is read into the
// result, so nothing patient-identifying reaches logs.
#pragma once

#include "marvis_render/volume.hpp"

#include <cstddef>
#include <stdexcept>
#include <string>

namespace marvis_render {

class VolumeReadError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Largest volume accepted, in voxels (a guard against corrupt headers).
constexpr std::size_t kMaxVoxels = std::size_t(1) << 30;

struct VolumeReadOptions {
  // For a DICOM directory: the Series Instance UID (0020,000E) to read; empty reads the
  // series with the most slices. The error for an unknown UID lists the directory's series.
  std::string series_uid;
  std::size_t max_voxels = kMaxVoxels;  // larger volumes are refused before allocating
};

// A directory is read as a DICOM series; a file by its content (ITK's readers probe it).
Volume readVolume(const std::string& path, const VolumeReadOptions& options = {});

}  // namespace marvis_render
