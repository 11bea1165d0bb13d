// Fuzz target: a transfer-function file's text (parseTransferFunction): parsed or refused with
// TransferFunctionError, and a parsed function has sorted points and finite colours that its
// lookup tables can use.
#include <marvis_msgs/fuzz_target.h>

#include <cmath>

#include "marvis_render/transfer_function.hpp"

MARVIS_FUZZ_TARGET {
  using namespace marvis_render;
  try {
    const TransferFunction tf = parseTransferFunction(marvis::fuzz::asText(data, size), "<fuzz>");
    MARVIS_FUZZ_CHECK(!tf.points.empty(), "at least one point");
    for (std::size_t i = 0; i < tf.points.size(); ++i) {
      const TfPoint& p = tf.points[i];
      MARVIS_FUZZ_CHECK(std::isfinite(p.value) && p.rgb.allFinite() && std::isfinite(p.opacity), "finite points");
      MARVIS_FUZZ_CHECK(i == 0 || tf.points[i - 1].value <= p.value, "points sorted by value");
    }
    MARVIS_FUZZ_CHECK(std::isfinite(tf.unit_distance_mm) && tf.unit_distance_mm > 0, "positive unit distance");
    const TransferFunction abs = tf.absolute(-1000.f, 3000.f);
    const Eigen::Vector4f c = abs.evaluate(0.5 * (abs.points.front().value + abs.points.back().value));
    MARVIS_FUZZ_CHECK(c.allFinite(), "a finite lookup");
    parseTransferFunction(formatTransferFunction(tf), "<formatted>");  // what we write, we read
  } catch (const TransferFunctionError&) {
  }
  return 0;
}
