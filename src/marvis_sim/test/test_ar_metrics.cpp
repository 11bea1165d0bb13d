// The live AR benchmark's figures against hand-computed answers.
#include "marvis_sim/ar_metrics.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace marvis_sim;

TEST(ArMetrics, QuantilesByNearestRankSkippingNaN) {
  std::vector<double> v;
  for (int i = 1; i <= 100; ++i) v.push_back(i);
  v.push_back(std::nan(""));
  const Quantiles q = quantilesOf(v);
  EXPECT_EQ(q.count, 100u);
  EXPECT_DOUBLE_EQ(q.p50, 50);
  EXPECT_DOUBLE_EQ(q.p95, 95);
  EXPECT_DOUBLE_EQ(q.max, 100);
  EXPECT_DOUBLE_EQ(q.mean, 50.5);
  EXPECT_EQ(quantilesOf({}).count, 0u);
  EXPECT_DOUBLE_EQ(quantilesOf({7}).p95, 7);
}

TEST(ArMetrics, PlacementErrorIsTheRmsDistanceOnThePoints) {
  const std::vector<Eigen::Vector3d> pts{{0, 0, 0}, {0.1, 0, 0}};
  Eigen::Affine3d a = Eigen::Affine3d::Identity(), b = Eigen::Affine3d::Identity();
  b.translation() = Eigen::Vector3d(0, 0.003, 0);  // 3 mm everywhere
  EXPECT_NEAR(placementRmsMm(pts, a, b), 3.0, 1e-9);
  // A turn of 0.01 rad about z through the origin moves the second point by 1 mm only.
  b = Eigen::Affine3d(Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitZ()));
  EXPECT_NEAR(placementRmsMm(pts, a, b), std::sqrt(0.5) * 1.0, 1e-3);
}

TEST(ArMetrics, MeanPoseOfSymmetricTurnsIsTheMiddle) {
  Eigen::Isometry3d mid = Eigen::Isometry3d::Identity();
  mid.linear() = Eigen::AngleAxisd(0.5, Eigen::Vector3d(1, 2, 0).normalized()).toRotationMatrix();
  mid.translation() = Eigen::Vector3d(0.1, 0.2, 0.3);
  std::vector<Eigen::Isometry3d> poses;
  for (double s : {-1.0, 1.0}) {
    Eigen::Isometry3d p = mid;
    p.linear() = mid.linear() * Eigen::AngleAxisd(0.1 * s, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    p.translation() += Eigen::Vector3d(0.01 * s, 0, 0);
    poses.push_back(p);
  }
  EXPECT_TRUE(meanPose(poses).isApprox(mid, 1e-9));
  EXPECT_THROW(meanPose({}), std::invalid_argument);
}

TEST(ArMetrics, PerturbationTurnsAboutTheCentre) {
  const Eigen::Vector3d c(0.1, 0, 0.5);
  const Eigen::Isometry3d p = perturbation(Eigen::Vector3d(0, 0, 2), 30, c, Eigen::Vector3d(0, 0.03, 0));
  EXPECT_TRUE((p * c).isApprox(c + Eigen::Vector3d(0, 0.03, 0), 1e-12));
  EXPECT_NEAR(Eigen::AngleAxisd(p.linear()).angle() * 180 / M_PI, 30, 1e-9);
}
