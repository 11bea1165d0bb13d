// Loading medical volumes with ITK: a DICOM series directory, NIfTI (.nii, .nii.gz), NRRD
// (.nrrd, .nhdr), MetaImage (.mha, .mhd + raw). The result keeps ITK's physical frame, which
// is LPS in millimetres for every format (ITK converts NIfTI's RAS itself); CT values are
// in Hounsfield units (DICOM rescale slope and intercept applied). ITK stays inside
// volume_itk.cpp: its headers are slow to compile.
//
// Errors (missing, truncated, corrupt, unsupported, absurdly large, a directory without a
// DICOM series) throw VolumeReadError naming the path and the problem. No DICOM field other
// than the geometry is read into the result, so nothing patient-identifying reaches logs.
#pragma once

#include "marvis_render/volume.hpp"
#include "marvis_render/volume_io.hpp"  // VolumeReadError, kMaxVoxels

#include <string>

namespace marvis_render {

// A directory is read as a DICOM series (the series with the most slices when there are
// several); a file by its content (ITK's readers probe it).
Volume loadVolumeItk(const std::string& path, std::size_t max_voxels = kMaxVoxels);

}  // namespace marvis_render
