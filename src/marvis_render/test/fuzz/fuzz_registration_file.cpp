// Fuzz target: a saved registration file (loadRegistration): loaded or refused with a
// std::runtime_error, and a loaded placement is a finite rotation and positive scale.
#include <marvis_msgs/fuzz_target.h>

#include <stdexcept>

#include "marvis_render/registration_file.hpp"

MARVIS_FUZZ_TARGET {
  using namespace marvis_render;
  const marvis::fuzz::InputFile file(data, size, ".yaml");
  try {
    const SavedRegistration r = loadRegistration(file.path());
    const Placement& p = r.placement;
    MARVIS_FUZZ_CHECK(p.rotation.allFinite() && p.translation.allFinite() && p.scale.allFinite(), "finite placement");
    MARVIS_FUZZ_CHECK((p.rotation * p.rotation.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-3, "a rotation");
    MARVIS_FUZZ_CHECK(p.scale.minCoeff() > 0, "positive scale");
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
