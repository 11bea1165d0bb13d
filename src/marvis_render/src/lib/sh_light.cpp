#include "marvis_render/sh_light.hpp"

#include <algorithm>
#include <cmath>

namespace marvis_render {

SceneLight sceneLightFromSh(const marvis_lighting::ShCoefficients& sh, const marvis_lighting::DominantLight& light,
                            double exposure) {
  auto diffuse = [&](const Eigen::Vector3f& n) {
    const Eigen::Vector3d e = marvis_lighting::irradiance(sh, n.cast<double>()) * (exposure / M_PI);
    return Eigen::Vector3f(e.cwiseMax(0.0).cast<float>());
  };
  SceneLight out = SceneLight::fromFunction(diffuse, light.direction.cast<float>(),
                                            (light.colour.cwiseMax(0.0) * exposure).cast<float>());
  if (exposure > 0) return out;
  // Automatic exposure: the brightest normal's diffuse radiance becomes 1 (white).
  float brightest = 0;
  for (const Eigen::Vector3f& e : out.irradiance) brightest = std::max(brightest, e.maxCoeff());
  const float scale = brightest > 0 ? 1.0f / brightest : 1.0f;
  out.scaleDiffuse(scale);
  out.dominant_colour = (light.colour.cwiseMax(0.0).cast<float>() * scale);
  return out;
}

}  // namespace marvis_render
