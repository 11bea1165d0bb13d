// The 6x6 normal equations of a point-to-plane alignment (three rotation, three translation
// parameters), summed over pairs in double, and their Gauss-Newton step by Cholesky. Shared by
// the tracker's projective ICP (icp.cpp) and the head-pose estimator's refinement
// (head_pose_estimator.cpp); each builds its own Jacobians.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <optional>

namespace marvis_tracking {

struct NormalEquations {
  double H[6][6] = {};  // upper triangle
  double g[6] = {};
  double sum_r2 = 0;
  int count = 0;

  void add(const float J[6], float r) {
    for (int i = 0; i < 6; ++i) {
      for (int j = i; j < 6; ++j) H[i][j] += double(J[i]) * J[j];
      g[i] += double(J[i]) * r;
    }
    sum_r2 += double(r) * r;
    ++count;
  }
  void merge(const NormalEquations& o) {
    for (int i = 0; i < 6; ++i) {
      for (int j = i; j < 6; ++j) H[i][j] += o.H[i][j];
      g[i] += o.g[i];
    }
    sum_r2 += o.sum_r2;
    count += o.count;
  }
  Eigen::Matrix<double, 6, 6> matrix() const {
    Eigen::Matrix<double, 6, 6> m;
    for (int i = 0; i < 6; ++i)
      for (int j = i; j < 6; ++j) m(i, j) = m(j, i) = H[i][j];
    return m;
  }
  // The step x minimising |J x + r|^2: H x = -g. None when H is not positive definite or the
  // step is not finite.
  std::optional<Eigen::Matrix<double, 6, 1>> step() const {
    const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt(matrix());
    if (llt.info() != Eigen::Success) return std::nullopt;
    const Eigen::Matrix<double, 6, 1> x = llt.solve(-Eigen::Map<const Eigen::Matrix<double, 6, 1>>(g));
    if (!x.allFinite()) return std::nullopt;
    return x;
  }
};

}  // namespace marvis_tracking
