// Reading medical volumes, the one reader that every node, tool, simulator and benchmark
// uses (so that their geometry cannot disagree): ITK's, for a DICOM series directory, NIfTI
// (.nii, .nii.gz), NRRD (.nrrd, .nhdr) and MetaImage (.mha, .mhd + raw). The result keeps
// ITK's physical frame, which is LPS in millimetres for every format (ITK converts NIfTI's
// RAS itself); CT values are in Hounsfield units (DICOM rescale slope and intercept
// applied). ITK stays inside volume_io.cpp and itk_reader.cpp: its headers are slow to
// compile and bundle their own Eigen.
//
// Errors (missing, truncated, corrupt, unsupported, absurdly large, a directory without a
// DICOM series, an unknown series UID, a reader that crashed or hung on the file) throw VolumeReadError naming the path
// and the problem; nothing is printed. No DICOM field other than the geometry is read into the result, so nothing
// patient-identifying reaches logs.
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
  // A file from outside is parsed in a child process (marvis_volume_reader), so that a crash
  // or an endless loop in ITK, GDCM or MetaIO on a malformed file is a VolumeReadError here,
  // not the end of the node. false parses in this process (the fuzz targets, which look for
  // exactly those crashes); so does a build whose reader program cannot be found.
  bool isolated = true;
  double timeout_s = 600;  // the child is stopped after this long
};

// A directory is read as a DICOM series; a file by its content (ITK's readers probe it).
Volume readVolume(const std::string& path, const VolumeReadOptions& options = {});

// The reader program that isolated reads run: $MARVIS_VOLUME_READER, else this build's
// (devel space, then install space); empty when none exists.
std::string volumeReaderProgram();

}  // namespace marvis_render
