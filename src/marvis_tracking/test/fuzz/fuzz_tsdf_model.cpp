// Fuzz target: a saved model (.tsdf, TsdfVolume::load, as the tracker's ~load_model and
// its respawn read it): loaded or refused with std::runtime_error, and a loaded model can be
// ray cast.
#include <marvis_msgs/fuzz_target.h>

#include <stdexcept>

#include "marvis_tracking/tsdf_volume.hpp"

MARVIS_FUZZ_TARGET {
  using namespace marvis_tracking;
  const marvis::fuzz::InputFile file(data, size, ".tsdf");
  try {
    const TsdfVolume model = TsdfVolume::load(file.path());
    MARVIS_FUZZ_CHECK(model.voxelDims().minCoeff() > 0 && model.voxelSize() > 0, "a model has a grid");
    MARVIS_FUZZ_CHECK(model.memoryBytes() < (std::size_t(1) << 32), "a model's memory is bounded");
    const PinholeCameraf camera{32, 24, 30.f, 30.f, 15.5f, 11.5f};
    Eigen::Isometry3f camera_from_model = Eigen::Isometry3f::Identity();
    camera_from_model.translation() = Eigen::Vector3f(0, 0, 0.3f);
    model.rayCast(camera, camera_from_model);
  } catch (const std::runtime_error&) {
  }
  return 0;
}
