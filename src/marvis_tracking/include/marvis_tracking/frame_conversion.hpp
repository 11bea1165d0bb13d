// OpenNI2 frame buffers to OpenCV images. Both copy, because OpenNI2 reuses a frame's buffer
// as soon as the frame is released.
#pragma once

#include <cstddef>
#include <opencv2/core.hpp>

#include "marvis_tracking/result.hpp"

namespace marvis_tracking {

// PIXEL_FORMAT_DEPTH_1_MM (uint16 millimetres, 0 = no reading) to CV_16UC1 with the same
// values: the "16UC1" encoding of REP 118, where 0 also means invalid. stride_bytes 0 means
// rows are packed.
Result<cv::Mat> depthBufferToMat(const void* data, std::size_t data_bytes, int width, int height, int stride_bytes = 0);

// PIXEL_FORMAT_RGB888 to CV_8UC3 kept in R, G, B order (sensor_msgs encoding "rgb8").
Result<cv::Mat> rgbBufferToMat(const void* data, std::size_t data_bytes, int width, int height, int stride_bytes = 0);

}  // namespace marvis_tracking
