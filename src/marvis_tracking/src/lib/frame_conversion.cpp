#include "marvis_tracking/frame_conversion.hpp"

#include <cstdint>
#include <string>

namespace marvis_tracking {
namespace {

Result<cv::Mat> copyBuffer(const char* what, const void* data, std::size_t data_bytes, int width, int height,
                           int stride_bytes, int cv_type) {
  const std::size_t pixel_bytes = CV_ELEM_SIZE(cv_type);
  if (data == nullptr) return Result<cv::Mat>::failure(std::string(what) + " frame has no data");
  if (width <= 0 || height <= 0)
    return Result<cv::Mat>::failure(std::string(what) + " frame size " + std::to_string(width) + "x" +
                                    std::to_string(height) + " is not positive");
  const std::size_t row_bytes = pixel_bytes * static_cast<std::size_t>(width);
  const std::size_t stride = stride_bytes == 0 ? row_bytes : static_cast<std::size_t>(stride_bytes);
  if (stride_bytes < 0 || stride < row_bytes)
    return Result<cv::Mat>::failure(std::string(what) + " frame stride " + std::to_string(stride_bytes) +
                                    " bytes is below the " + std::to_string(row_bytes) + " bytes of one row");
  const std::size_t needed = stride * static_cast<std::size_t>(height - 1) + row_bytes;
  if (data_bytes < needed)
    return Result<cv::Mat>::failure(std::string(what) + " frame holds " + std::to_string(data_bytes) + " bytes, " +
                                    std::to_string(width) + "x" + std::to_string(height) + " needs " +
                                    std::to_string(needed));
  // cv::Mat does not write through this header; clone() makes the owned copy.
  const cv::Mat view(height, width, cv_type, const_cast<void*>(data), stride);
  return view.clone();
}

}  // namespace

Result<cv::Mat> depthBufferToMat(const void* data, std::size_t data_bytes, int width, int height, int stride_bytes) {
  return copyBuffer("depth", data, data_bytes, width, height, stride_bytes, CV_16UC1);
}

Result<cv::Mat> rgbBufferToMat(const void* data, std::size_t data_bytes, int width, int height, int stride_bytes) {
  return copyBuffer("colour", data, data_bytes, width, height, stride_bytes, CV_8UC3);
}

}  // namespace marvis_tracking
