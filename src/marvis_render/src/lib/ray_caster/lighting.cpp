// The ray caster's light (SceneLight): a headlight, the octahedral irradiance table's
// directions, and the clamped quadratic fitted to the irradiance when it fits.
#include "lighting_shared.hpp"

#include <algorithm>
#include <cmath>

namespace marvis_render {

using ray_cast::diffuseLookup;
using ray_cast::diffuseQuadratic;

SceneLight SceneLight::headlight() {
  const Eigen::Vector3f dir = Eigen::Vector3f(0.0f, -0.3f, -1.0f).normalized();
  return fromFunction([&](const Eigen::Vector3f& n) { return Eigen::Vector3f::Constant(std::max(0.0f, n.dot(dir))); },
                      dir, Eigen::Vector3f::Ones());
}

Eigen::Vector3f SceneLight::octDecode(float u, float v) {
  float x = 2 * u - 1, y = 2 * v - 1;
  const float z = 1 - std::abs(x) - std::abs(y);
  if (z < 0) {
    const float ox = x;
    x = (1 - std::abs(y)) * (ox >= 0 ? 1 : -1);
    y = (1 - std::abs(ox)) * (y >= 0 ? 1 : -1);
  }
  return Eigen::Vector3f(x, y, z).normalized();
}

bool SceneLight::acceptQuadratic(const std::vector<Eigen::Vector3f>& normals,
                                 const std::vector<Eigen::Vector3f>& values) {
  auto terms = [](const Eigen::Vector3f& n) {
    Eigen::Matrix<double, 9, 1> t;
    t << 1, n.x(), n.y(), n.z(), n.x() * n.y(), n.y() * n.z(), n.x() * n.z(), n.x() * n.x(), n.y() * n.y();
    return t;
  };
  quadratic.assign(9, Eigen::Vector4f::Zero());
  float largest = 0;
  for (const Eigen::Vector3f& v : values) largest = std::max(largest, v.cwiseAbs().maxCoeff());
  if (largest == 0) return true;  // black: q = 0
  for (int c = 0; c < 3; ++c) {
    // Least squares over the directions the function lights; they must span the 9 terms.
    std::vector<int> lit;
    for (std::size_t i = 0; i < values.size(); ++i)
      if (values[i][c] > 1e-6f * largest) lit.push_back(int(i));
    if (lit.empty()) continue;  // this channel is black
    if (lit.size() < 30) return false;
    Eigen::MatrixXd a(lit.size(), 9);
    Eigen::VectorXd b(lit.size());
    for (std::size_t r = 0; r < lit.size(); ++r) {
      a.row(r) = terms(normals[lit[r]]).transpose();
      b[r] = values[lit[r]][c];
    }
    const Eigen::VectorXd q = a.colPivHouseholderQr().solve(b);
    for (int k = 0; k < 9; ++k) quadratic[k][c] = float(q[k]);
  }
  for (std::size_t i = 0; i < normals.size(); ++i) {
    float e[3];
    diffuseQuadratic(*this, normals[i].x(), normals[i].y(), normals[i].z(), e);
    for (int c = 0; c < 3; ++c)
      if (std::abs(e[c] - values[i][c]) > 1e-4f * largest) return false;
  }
  return true;
}

void SceneLight::scaleDiffuse(float scale) {
  for (Eigen::Vector3f& e : irradiance) e *= scale;
  for (Eigen::Vector4f& q : quadratic) q *= scale;
}

Eigen::Vector3f SceneLight::diffuseAt(const Eigen::Vector3f& n) const {
  Eigen::Vector3f out;
  diffuseLookup(*this, n.x(), n.y(), n.z(), out.data());
  return out;
}

}  // namespace marvis_render
