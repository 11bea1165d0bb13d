// Fuzz target: a trajectory file (TUM RGB-D format, loadTrajectory, as the recording generator's
// --trajectory reads it): loaded or refused with std::runtime_error, and a loaded trajectory
// is a bounded number of finite rigid poses at the frame rate.
#include <marvis_msgs/fuzz_target.h>

#include <cmath>
#include <stdexcept>

#include "marvis_sim/motion.hpp"

MARVIS_FUZZ_TARGET {
  const marvis::fuzz::InputFile file(data, size, ".txt");
  try {
    const marvis_sim::Trajectory poses = marvis_sim::loadTrajectory(file.path(), 30.0);
    MARVIS_FUZZ_CHECK(!poses.empty(), "at least one pose");
    for (const marvis_sim::PoseSample& p : poses) {
      MARVIS_FUZZ_CHECK(std::isfinite(p.time) && p.camera_from_head.matrix().allFinite(), "finite poses");
      MARVIS_FUZZ_CHECK(std::abs(p.camera_from_head.linear().determinant() - 1) < 1e-6, "rigid poses");
    }
  } catch (const std::runtime_error&) {
  }
  return 0;
}
