#include "marvis_render/iso_surface.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace marvis_render;

namespace {
Volume makeVolume(int n, double spacing, const std::function<double(const Eigen::Vector3d&)>& f) {
  Volume v;
  v.size = Eigen::Vector3i(n, n, n);
  v.spacing = Eigen::Vector3d::Constant(spacing);
  v.data.resize(v.voxelCount());
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) v.at(i, j, k) = float(f(v.indexToPhysical() * Eigen::Vector3d(i, j, k)));
  return v;
}
}  // namespace

TEST(CubicRoot, FindsTheFirstOfThreeRoots) {
  // (t - 1)(t - 2)(t - 3) = t^3 - 6 t^2 + 11 t - 6
  double r = 0;
  ASSERT_TRUE(firstCubicRoot(1, -6, 11, -6, 0.0, 10.0, r));
  EXPECT_NEAR(r, 1.0, 1e-12);
  ASSERT_TRUE(firstCubicRoot(1, -6, 11, -6, 1.5, 10.0, r));
  EXPECT_NEAR(r, 2.0, 1e-12);
  EXPECT_FALSE(firstCubicRoot(1, -6, 11, -6, 3.5, 10.0, r));
  // A double root touching zero between two extrema inside the interval.
  ASSERT_TRUE(firstCubicRoot(0, 1, -2, 1 - 1e-8, 0.0, 3.0, r));
  EXPECT_NEAR(r, 1.0, 1e-3);
}

TEST(IsoSurface, PlaneIsExact) {
  // A linear field is reproduced exactly by trilinear interpolation: the iso-surface is
  // the plane x + 2y + 3z = 60 (mm).
  const Volume v = makeVolume(24, 1.5, [](const Eigen::Vector3d& p) { return p.x() + 2 * p.y() + 3 * p.z(); });
  IsoSurface iso(v, 60.0f);
  const Eigen::Vector3d o(-5, 3.3, 2.7), d = Eigen::Vector3d(1, 0.2, 0.1).normalized();
  double t = 0;
  ASSERT_TRUE(iso.intersect(o, d, 0.0, 100.0, t));
  const Eigen::Vector3d p = v.indexToPhysical() * (o + t * d);
  EXPECT_NEAR(p.x() + 2 * p.y() + 3 * p.z(), 60.0, 1e-9);
  // The gradient per index unit is the field's gradient times the spacing.
  const Eigen::Vector3d g = iso.gradient(o + t * d);
  EXPECT_NEAR(g.x(), 1.5, 1e-5);
  EXPECT_NEAR(g.y(), 3.0, 1e-5);
  EXPECT_NEAR(g.z(), 4.5, 1e-5);
}

TEST(IsoSurface, SphereDepthMatchesTheAnalyticValue) {
  // f = |p - c|^2 with iso R^2: per axis, linear interpolation of x^2 errs by at most h^2/4,
  // so the interpolated sphere lies within 3 h^2 / (8 R) of the true one.
  const double h = 1.0, R = 20.0;
  const Eigen::Vector3d c(31.5, 30.25, 32.0);
  const Volume v = makeVolume(64, h, [&](const Eigen::Vector3d& p) { return (p - c).squaredNorm(); });
  IsoSurface iso(v, float(R * R));
  const double tol = 3 * h * h / (8 * R) + 1e-4;
  int hits = 0;
  for (double y = -18; y <= 18; y += 3.0)
    for (double x = -18; x <= 18; x += 3.0) {
      // Rays parallel to +z through (c.x + x, c.y + y).
      const Eigen::Vector3d o(c.x() + x, c.y() + y, -10.0), d(0, 0, 1);
      const double r2 = x * x + y * y;
      double t = 0;
      const bool hit = iso.intersect(o, d, 0.0, 200.0, t);
      if (r2 > (R + tol) * (R + tol)) {
        EXPECT_FALSE(hit) << x << "," << y;
        continue;
      }
      if (r2 > (R - 1) * (R - 1)) continue;  // grazing rays: hit or miss both allowed
      ASSERT_TRUE(hit) << x << "," << y;
      const double analytic = (c.z() - std::sqrt(R * R - r2)) - o.z();
      EXPECT_NEAR(t, analytic, tol / std::max(0.2, std::sqrt(1 - r2 / (R * R)))) << x << "," << y;
      ++hits;
    }
  EXPECT_GT(hits, 100);
}

TEST(IsoSurface, RejectsTinyVolumes) {
  Volume v;
  v.size = Eigen::Vector3i(1, 5, 5);
  v.data.resize(25);
  EXPECT_THROW(IsoSurface(v, 0.5f), std::invalid_argument);
}
