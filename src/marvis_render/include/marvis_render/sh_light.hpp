// The ray caster's light from a spherical-harmonics estimate (marvis_msgs/SphericalHarmonics,
// via marvis_lighting): diffuse irradiance E(n)/pi from marvis_lighting::irradiance, tabulated
// over normals, and the dominant light for the specular term (q = q_ea + Dl + Sl).
#pragma once

#include "marvis_render/ray_caster.hpp"

#include <marvis_lighting/light_probe.hpp>
#include <marvis_lighting/spherical_harmonics.hpp>

namespace marvis_render {

// sh and light in the camera frame. `exposure` scales both (the probe's units are arbitrary);
// exposure <= 0 scales them so that the brightest normal's diffuse radiance is 1.
SceneLight sceneLightFromSh(const marvis_lighting::ShCoefficients& sh, const marvis_lighting::DominantLight& light,
                            double exposure = 1.0);

}  // namespace marvis_render
