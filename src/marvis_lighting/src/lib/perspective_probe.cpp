#include "marvis_lighting/perspective_probe.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace marvis_lighting {
namespace {

constexpr int kSub = 8;  // sub-cells per crop pixel side

Eigen::Vector3d rayThrough(const PinholeCamera& K, double px, double py) {
  return Eigen::Vector3d((px - K.cx) / K.fx, (py - K.cy) / K.fy, 1.0).normalized();
}

Eigen::Vector2d project(const PinholeCamera& K, const Eigen::Vector3d& d) {
  return {K.fx * d.x() / d.z() + K.cx, K.fy * d.y() / d.z() + K.cy};
}

// Algebraic (Kasa) circle through points, as the detector's refinement fits its outline.
Circle fitCircle(const std::vector<Eigen::Vector2d>& pts) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& p : pts) {
    const Eigen::Vector3d row(p.x(), p.y(), 1.0);
    A += row * row.transpose();
    b -= row * p.squaredNorm();
  }
  const Eigen::Vector3d s = A.ldlt().solve(b);
  Circle c{-s(0) / 2, -s(1) / 2, 0};
  c.radius = std::sqrt(c.x * c.x + c.y * c.y - s(2));
  return c;
}

// Two unit vectors completing `axis` to an orthonormal frame.
void completeFrame(const Eigen::Vector3d& axis, Eigen::Vector3d& e1, Eigen::Vector3d& e2) {
  e1 = axis.unitOrthogonal();
  e2 = axis.cross(e1);
}

// Solid angle of the spherical triangle of unit vectors a, b, c (Van Oosterom & Strackee).
double triangleSolidAngle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return 2.0 * std::atan2(std::abs(a.dot(b.cross(c))), 1.0 + a.dot(b) + b.dot(c) + c.dot(a));
}

// Integrals of the 9 basis functions over the cap of half-angle alpha around a unit axis
// (zonal harmonics: 2 pi Y_lm(axis) int_cos(alpha)^1 P_l).
std::array<double, kShCount> capIntegrals(const Eigen::Vector3d& axis, double sin_alpha) {
  const double c = std::sqrt(1 - sin_alpha * sin_alpha);
  const double band[3] = {1 - c, 0.5 * (1 - c * c), 0.5 * c * (1 - c * c)};
  const int l_of[kShCount] = {0, 1, 1, 1, 2, 2, 2, 2, 2};
  const auto y = shBasis(axis);
  std::array<double, kShCount> out;
  for (int i = 0; i < kShCount; ++i) out[i] = 2 * M_PI * y[i] * band[l_of[i]];
  return out;
}

// Near the rim the solid angle per image area grows without bound: a rim pixel's value (an
// area mean) stands for directions it covers mostly by area at larger delta, by solid angle
// at smaller. With the radiance taken as linear in delta between the pixel and its inner
// neighbour q (each value at its area-mean delta), the pixel's integral gains
// c (L_p - L_q), c = (sum Y omega delta - mean_delta_p sum Y omega) / (mean_delta_p - mean_delta_q).
void addRimGradient(int w, const std::vector<double>& inside, const std::vector<double>& area_delta,
                    const std::vector<std::array<double, kShCount>>& sum,
                    const std::vector<std::array<double, kShCount>>& sum_delta,
                    std::vector<std::array<double, kShCount>>& weight) {
  constexpr double kRimDelta = 0.6;  // rad; further in, area and solid angle agree
  for (int y = 0; y < w; ++y)
    for (int x = 0; x < w; ++x) {
      const int p = y * w + x;
      if (inside[p] <= 0) continue;
      const double dp = area_delta[p] / inside[p];
      if (dp > kRimDelta) continue;
      Eigen::Vector2d u(x + 0.5 - w / 2.0, y + 0.5 - w / 2.0);
      if (u.norm() < 1e-9) continue;
      u.normalize();
      const int qx = int(std::floor(x + 0.5 - u.x())), qy = int(std::floor(y + 0.5 - u.y()));
      if (qx < 0 || qy < 0 || qx >= w || qy >= w) continue;
      const int q = qy * w + qx;
      if (inside[q] <= 0) continue;
      const double dq = area_delta[q] / inside[q];
      if (dq - dp < 1e-3) continue;
      for (int k = 0; k < kShCount; ++k) {
        const double c = (sum_delta[p][k] - dp * sum[p][k]) / (dp - dq);
        weight[p][k] += c;
        weight[q][k] -= c;
      }
    }
}

}  // namespace

Circle circleOfCone(const PinholeCamera& K, const BallCone& cone) {
  // As the detector sees it: the outline's points on rays uniform in image angle from the
  // outline's centre, fitted with a circle (the outline is an ellipse off the axis).
  const double cos_alpha = std::sqrt(1 - cone.sin_alpha * cone.sin_alpha);
  auto insideCone = [&](const Eigen::Vector2d& p) { return rayThrough(K, p.x(), p.y()).dot(cone.axis) > cos_alpha; };
  Eigen::Vector2d centre = project(K, cone.axis);
  const double r_guess = K.fx * std::tan(std::asin(cone.sin_alpha));
  Circle fit;
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<Eigen::Vector2d> outline;
    for (int k = 0; k < 128; ++k) {
      const Eigen::Vector2d dir(std::cos(2 * M_PI * k / 128), std::sin(2 * M_PI * k / 128));
      double lo = 0.5 * r_guess, hi = 2.0 * r_guess;  // inside at lo, outside at hi
      for (int it = 0; it < 40; ++it) {
        const double mid = 0.5 * (lo + hi);
        (insideCone(centre + mid * dir) ? lo : hi) = mid;
      }
      outline.push_back(centre + 0.5 * (lo + hi) * dir);
    }
    fit = fitCircle(outline);
    centre = Eigen::Vector2d(fit.x, fit.y);
  }
  return fit;
}

BallCone coneOfCircle(const PinholeCamera& K, const Circle& ball) {
  if (!(K.fx > 0 && K.fy > 0) || !(ball.radius > 0))
    throw std::invalid_argument("coneOfCircle: bad intrinsics or circle");
  // First guess: the rays through the circle's ends along the line from the principal point.
  Eigen::Vector2d radial(ball.x - K.cx, ball.y - K.cy);
  radial = radial.norm() > 1e-9 ? radial.normalized() : Eigen::Vector2d(1, 0);
  const Eigen::Vector3d d1 = rayThrough(K, ball.x - ball.radius * radial.x(), ball.y - ball.radius * radial.y());
  const Eigen::Vector3d d2 = rayThrough(K, ball.x + ball.radius * radial.x(), ball.y + ball.radius * radial.y());
  BallCone cone{(d1 + d2).normalized(), std::sin(0.5 * std::acos(std::clamp(d1.dot(d2), -1.0, 1.0)))};
  // The image of a cone off the axis is an ellipse: correct until its fitted circle is `ball`.
  for (int it = 0; it < 5; ++it) {
    const Circle seen = circleOfCone(K, cone);
    const Eigen::Vector2d centre = project(K, cone.axis) + Eigen::Vector2d(ball.x - seen.x, ball.y - seen.y);
    cone.axis = rayThrough(K, centre.x(), centre.y());
    const double alpha = std::asin(cone.sin_alpha) * ball.radius / seen.radius;
    cone.sin_alpha = std::sin(alpha);
  }
  return cone;
}

bool reflectedOnCone(const BallCone& cone, const Eigen::Vector3d& ray, Eigen::Vector3d& dir) {
  // Units of the distance to the ball's centre: centre at `axis`, radius sin(alpha).
  const double b = ray.dot(cone.axis), s2 = cone.sin_alpha * cone.sin_alpha, disc = b * b - (1 - s2);
  if (disc < 0 || b <= 0) {
    // Missed: the grazing ray nearest to it, which passes unreflected.
    const Eigen::Vector3d side = (ray - b * cone.axis).normalized();
    dir = std::sqrt(1 - s2) * cone.axis + cone.sin_alpha * side;
    return false;
  }
  const double t = b - std::sqrt(disc);
  const Eigen::Vector3d n = (t * ray - cone.axis) / cone.sin_alpha;
  dir = ray - 2.0 * ray.dot(n) * n;
  return true;
}

ProbeTable makePerspectiveProbeTable(int w, const PinholeCamera& K, const Circle& ball) {
  if (w < 2) throw std::invalid_argument("probe table: w must be at least 2");
  const BallCone cone = coneOfCircle(K, ball);
  const int n = w * kSub;
  auto imagePoint = [&](double i, double j) {  // sub-cell grid coordinates -> ray
    return rayThrough(K, ball.x + (2.0 * i / n - 1) * ball.radius, ball.y + (2.0 * j / n - 1) * ball.radius);
  };
  // Reflected directions at the sub-cell corners (clamped to the rim outside the ball).
  std::vector<Eigen::Vector3d> corner((n + 1) * (n + 1));
  std::vector<char> hit((n + 1) * (n + 1));
#pragma omp parallel for
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      hit[j * (n + 1) + i] = reflectedOnCone(cone, imagePoint(i, j), corner[j * (n + 1) + i]);
  ProbeTable t;
  t.w = w;
  t.mapping = ProbeMapping::kMirrorBall;
  // Per crop pixel: basis x solid angle, the same times the angle delta from the blind cone,
  // the share on the ball, the area-mean delta, the solid angle near the blind cone.
  std::vector<std::array<double, kShCount>> sum(w * w), sum_delta(w * w);
  std::vector<double> inside(w * w, 0.0), area_delta(w * w, 0.0), rim_omega(w * w, 0.0);
  const double alpha = std::asin(cone.sin_alpha);
  auto deltaOf = [&](const Eigen::Vector3d& dir) {
    return std::acos(std::clamp(dir.dot(cone.axis), -1.0, 1.0)) - alpha;
  };
#pragma omp parallel for
  for (int y = 0; y < w; ++y)
    for (int x = 0; x < w; ++x) {
      const int p = y * w + x;
      std::array<double, kShCount> acc{}, acc_delta{};
      for (int sy = 0; sy < kSub; ++sy)
        for (int sx = 0; sx < kSub; ++sx) {
          const int i = x * kSub + sx, j = y * kSub + sy;
          Eigen::Vector3d centre;
          if (reflectedOnCone(cone, imagePoint(i + 0.5, j + 0.5), centre)) {
            inside[p] += 1.0 / (kSub * kSub);
            area_delta[p] += deltaOf(centre) / (kSub * kSub);
          }
          const int ia = j * (n + 1) + i, ib = ia + 1, ic = ia + n + 2, id = ia + n + 1;
          if (!(hit[ia] || hit[ib] || hit[ic] || hit[id])) continue;  // wholly off the ball
          const Eigen::Vector3d &a = corner[ia], &b = corner[ib], &c = corner[ic], &d = corner[id];
          const double omega = triangleSolidAngle(a, b, c) + triangleSolidAngle(a, c, d);
          const Eigen::Vector3d dir = (a + b + c + d).normalized();
          const auto y9 = shBasis(dir);
          const double delta = deltaOf(dir);
          for (int k = 0; k < kShCount; ++k) {
            acc[k] += y9[k] * omega;
            acc_delta[k] += y9[k] * omega * delta;
          }
          if (delta < 0.2) rim_omega[p] += omega;
        }
      sum[p] = acc;
      sum_delta[p] = acc_delta;
    }
  // The blind cone behind the ball: the rim's radiance, shared by solid angle.
  const auto blind = capIntegrals(cone.axis, cone.sin_alpha);
  double rim_total = 0;
  for (int p = 0; p < w * w; ++p) rim_total += inside[p] > 0 ? rim_omega[p] : 0.0;
  std::vector<std::array<double, kShCount>> weight(w * w);
  for (int p = 0; p < w * w; ++p)
    for (int k = 0; k < kShCount; ++k) weight[p][k] = sum[p][k] + blind[k] * rim_omega[p] / rim_total;
  addRimGradient(w, inside, area_delta, sum, sum_delta, weight);
  for (int p = 0; p < w * w; ++p) {
    if (inside[p] <= 0) continue;
    t.pixels.push_back(p);
    t.coverage.push_back(float(inside[p]));
    std::array<float, kShCount> wt;
    for (int k = 0; k < kShCount; ++k) wt[k] = float(weight[p][k] / inside[p]);
    t.weight.push_back(wt);
  }
  addBackground(t);
  return t;
}

}  // namespace marvis_lighting
