#include "marvis_render/sh_light.hpp"

#include <cmath>

namespace marvis_render {

SceneLight sceneLightFromSh(const marvis_lighting::ShCoefficients& sh, const marvis_lighting::DominantLight& light,
                            double exposure) {
  auto diffuse = [&](const Eigen::Vector3f& n) {
    const Eigen::Vector3d e = marvis_lighting::irradiance(sh, n.cast<double>()) * (exposure / M_PI);
    return Eigen::Vector3f(e.cwiseMax(0.0).cast<float>());
  };
  return SceneLight::fromFunction(diffuse, light.direction.cast<float>(),
                                  (light.colour.cwiseMax(0.0) * exposure).cast<float>());
}

}  // namespace marvis_render
