// Internal: ITK reading behind a plain interface. ITK bundles its own Eigen, which clashes
// with the system Eigen, so this header and itk_reader.cpp use neither Eigen nor Volume.
#pragma once

#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

namespace marvis_render::itk_reader {

struct ItkError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct PlainVolume {
  std::array<int, 3> size{};
  std::array<double, 3> spacing{}, origin{};
  std::array<double, 9> direction{};  // row-major; columns are the index axes (LPS)
  std::vector<float> data;
  std::string description;
};

// Throws ItkError with a message that starts with the path.
PlainVolume readFile(const std::string& path, std::size_t max_voxels);
// The series `series_uid`, or the one with the most slices when it is empty.
PlainVolume readDicomSeries(const std::string& dir, const std::string& series_uid, std::size_t max_voxels);

}  // namespace marvis_render::itk_reader
