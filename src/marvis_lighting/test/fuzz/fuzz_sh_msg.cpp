// Fuzz target: a marvis_msgs/SphericalHarmonics message as any publisher could fill it (any
// floats), read as the renderer reads it (shFromMsg): refused with std::invalid_argument, or
// finite coefficients and a unit dominant direction that a lit render can use.
#include <marvis_lighting/sh_conversions.h>
#include <marvis_msgs/fuzz_target.h>

#include <cmath>

MARVIS_FUZZ_TARGET {
  marvis::fuzz::ByteReader in(data, size);
  // Mostly plausible values (small integers / 16), sometimes any float.
  const auto value = [&] {
    const uint8_t kind = in.take<uint8_t>();
    return kind < 200 ? in.take<int8_t>() / 16.f : in.take<float>();
  };
  marvis_msgs::SphericalHarmonics m;
  for (int i = 0; i < 9; ++i) m.red[i] = value(), m.green[i] = value(), m.blue[i] = value();
  m.dominant_direction.x = value(), m.dominant_direction.y = value(), m.dominant_direction.z = value();
  m.dominant_color.r = value(), m.dominant_color.g = value(), m.dominant_color.b = value();
  m.stale = in.take<uint8_t>() & 1;
  try {
    const marvis_lighting::ShEstimate e = marvis_lighting::shFromMsg(m);
    for (const auto& c : e.sh.rgb) MARVIS_FUZZ_CHECK(c.allFinite(), "finite coefficients");
    MARVIS_FUZZ_CHECK(e.dominant.colour.allFinite(), "a finite dominant colour");
    MARVIS_FUZZ_CHECK(std::abs(e.dominant.direction.norm() - 1) < 1e-6, "a unit dominant direction");
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
