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

// Sums of up to kPoints pairs in float, then folded into the double equations: the per-pair
// products in single precision, which the per-pair double work took a fifth of ICP's
// accumulation for (2e-8 relative on the sums of real frames).
struct PartialSums {
  static constexpr int kPoints = 64;
  float H[21] = {};  // upper triangle, row by row
  float g[6] = {};
  float sum_r2 = 0;
  int count = 0;

  // Adds a pair; folds into `into` when the block is full.
  void add(const float J[6], float r, NormalEquations& into) {
    int k = 0;
    for (int i = 0; i < 6; ++i) {
      for (int j = i; j < 6; ++j) H[k++] += J[i] * J[j];
      g[i] += J[i] * r;
    }
    sum_r2 += r * r;
    if (++count == kPoints) foldInto(into);
  }
  void foldInto(NormalEquations& into) {
    int k = 0;
    for (int i = 0; i < 6; ++i) {
      for (int j = i; j < 6; ++j) into.H[i][j] += H[k++];
      into.g[i] += g[i];
    }
    into.sum_r2 += sum_r2;
    into.count += count;
    *this = PartialSums();
  }
};

}  // namespace marvis_tracking
