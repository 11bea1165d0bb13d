#include "marvis_render/volume_io.hpp"

#include "itk_reader.hpp"

#include <sys/stat.h>

#include <cmath>

namespace marvis_render {
namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) { throw VolumeReadError(path + ": " + what); }

Volume toVolume(itk_reader::PlainVolume&& p, const std::string& path) {
  Volume v;
  for (int a = 0; a < 3; ++a) {
    v.size[a] = p.size[a];
    v.spacing[a] = p.spacing[a];
    v.origin[a] = p.origin[a];
    for (int b = 0; b < 3; ++b) v.direction(a, b) = p.direction[3 * a + b];
  }
  v.data = std::move(p.data);
  v.description = std::move(p.description);
  if (!(v.spacing.minCoeff() > 0) || !v.spacing.allFinite()) fail(path, "spacing must be positive");
  if (!v.origin.allFinite() || !v.direction.allFinite() ||
      (v.direction.transpose() * v.direction - Eigen::Matrix3d::Identity()).norm() > 1e-3)
    fail(path, "direction cosines are not orthonormal");
  for (float x : v.data)
    if (!std::isfinite(x)) fail(path, "contains NaN or infinite samples");
  return v;
}

}  // namespace

Volume readVolume(const std::string& path, const VolumeReadOptions& options) {
  struct stat st {};
  if (path.empty() || ::stat(path.c_str(), &st) != 0) fail(path, "no such file or directory");
  const bool directory = S_ISDIR(st.st_mode);
  if (!directory && st.st_size == 0) fail(path, "empty file");
  if (!directory && !options.series_uid.empty())
    fail(path, "a series UID chooses among the series of a DICOM directory; this is a file");
  try {
    return toVolume(directory ? itk_reader::readDicomSeries(path, options.series_uid, options.max_voxels)
                              : itk_reader::readFile(path, options.max_voxels),
                    path);
  } catch (const itk_reader::ItkError& e) {
    throw VolumeReadError(e.what());
  } catch (const std::bad_alloc&) {
    fail(path, "out of memory while reading");
  }
}

}  // namespace marvis_render
