// Fuzz target: a camera response curve file (ResponseCurve::load, the probe nodelet's
// ~response_curve): loaded or refused with std::runtime_error, and a loaded curve is finite,
// non-negative and non-decreasing, as the bracket merge needs.
#include <marvis_msgs/fuzz_target.h>

#include <cmath>
#include <stdexcept>

#include "marvis_lighting/hdr_bracket.hpp"

MARVIS_FUZZ_TARGET {
  using namespace marvis_lighting;
  const marvis::fuzz::InputFile file(data, size, ".txt");
  try {
    const ResponseCurve curve = ResponseCurve::load(file.path());
    for (int c = 0; c < 3; ++c)
      for (int v = 0; v < 256; ++v) {
        const float g = curve.inverse[v][c];
        MARVIS_FUZZ_CHECK(std::isfinite(g) && g >= 0, "finite, non-negative");
        MARVIS_FUZZ_CHECK(v == 0 || curve.inverse[v - 1][c] <= g, "non-decreasing");
      }
  } catch (const std::runtime_error&) {
  }
  return 0;
}
