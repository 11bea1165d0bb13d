// Fuzz target: a sensor_msgs/CameraInfo as any publisher could fill it (size, distortion
// model and any number of coefficients, K, R, P, any doubles), used as the nodelets use it
// (fuzz_camera_info.hpp).
#include "fuzz_camera_info.hpp"

MARVIS_FUZZ_TARGET {
  marvis::fuzz::ByteReader in(data, size);
  sensor_msgs::CameraInfo info;
  const bool small = in.take<uint8_t>() < 200;
  info.width = small ? in.take<uint8_t>() : in.take<uint32_t>();
  info.height = small ? in.take<uint8_t>() : in.take<uint32_t>();
  info.distortion_model = in.take<uint8_t>() < 200 ? "plumb_bob" : in.takeString(16);
  info.D.resize(in.take<uint8_t>() % 10);
  for (double& d : info.D) d = in.take<uint8_t>() < 128 ? in.take<int8_t>() * 0.01 : in.take<double>();
  // Mostly a plausible camera, perturbed: K and P from small integers, sometimes any double.
  const auto entry = [&](double plausible) {
    const uint8_t kind = in.take<uint8_t>();
    return kind < 160 ? plausible : kind < 220 ? in.take<int16_t>() * 0.5 : in.take<double>();
  };
  const double K[9] = {525, 0, 319.5, 0, 525, 239.5, 0, 0, 1};
  for (int i = 0; i < 9; ++i) info.K[i] = entry(K[i]);
  for (int i = 0; i < 9; ++i) info.R[i] = entry(i % 4 == 0 ? 1 : 0);
  const double P[12] = {525, 0, 319.5, 0, 0, 525, 239.5, 0, 0, 0, 1, 0};
  for (int i = 0; i < 12; ++i) info.P[i] = entry(P[i]);
  marvis_tracking::fuzz::useCameraInfo(info);
  return 0;
}
