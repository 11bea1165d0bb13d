// Fuzz target: an HDR environment file (.hdr, loadEnvironmentMap, as the recording generator
// and the benchmarks read the room's light): loaded or refused with std::runtime_error, and a
// loaded map is a 2:1 float RGB image whose SH projection is finite.
#include <marvis_msgs/fuzz_target.h>

#include <stdexcept>

#include "marvis_lighting/environment_map.hpp"

MARVIS_FUZZ_TARGET {
  using namespace marvis_lighting;
  const marvis::fuzz::InputFile file(data, size, ".hdr");
  try {
    const EnvironmentMap env = loadEnvironmentMap(file.path());
    MARVIS_FUZZ_CHECK(env.radiance.type() == CV_32FC3 && env.radiance.cols == 2 * env.radiance.rows,
                      "a 2:1 float RGB map");
    if (env.radiance.total() > 64 * 32) return 0;  // larger ones cost time, not coverage
    const ShCoefficients sh = projectToSh(env);
    for (const auto& c : sh.rgb) MARVIS_FUZZ_CHECK(c.allFinite(), "finite SH");
  } catch (const std::runtime_error&) {
  }
  return 0;
}
