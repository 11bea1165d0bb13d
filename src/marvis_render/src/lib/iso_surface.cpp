#include "marvis_render/iso_surface.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace marvis_render {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Amanatides-Woo traversal of a grid of cubic cells of side `cell` (index units).
struct GridWalk {
  Eigen::Vector3i pos, step, count;
  Eigen::Vector3d t_next, t_delta;

  GridWalk(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t, double cell, const Eigen::Vector3i& cells)
      : count(cells) {
    const Eigen::Vector3d p = o + t * d;
    for (int a = 0; a < 3; ++a) {
      pos(a) = std::clamp(int(std::floor(p(a) / cell)), 0, cells(a) - 1);
      if (d(a) > 0) {
        step(a) = 1;
        t_next(a) = t + ((pos(a) + 1) * cell - p(a)) / d(a);
        t_delta(a) = cell / d(a);
      } else if (d(a) < 0) {
        step(a) = -1;
        t_next(a) = t + (pos(a) * cell - p(a)) / d(a);
        t_delta(a) = -cell / d(a);
      } else {
        step(a) = 0;
        t_next(a) = kInf;
        t_delta(a) = kInf;
      }
    }
  }
  double exitT() const { return t_next.minCoeff(); }
  // Moves to the next cell; false once the walk leaves the grid.
  bool advance() {
    int a = 0;
    if (t_next(1) < t_next(a)) a = 1;
    if (t_next(2) < t_next(a)) a = 2;
    pos(a) += step(a);
    t_next(a) += t_delta(a);
    return pos(a) >= 0 && pos(a) < count(a);
  }
};

bool clipToBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& hi, double& t0, double& t1) {
  for (int a = 0; a < 3; ++a) {
    if (d(a) == 0) {
      if (o(a) < 0 || o(a) > hi(a)) return false;
      continue;
    }
    double ta = (0 - o(a)) / d(a), tb = (hi(a) - o(a)) / d(a);
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t0 <= t1;
}

double cubic(double a, double b, double c, double d, double t) { return ((a * t + b) * t + c) * t + d; }

bool bisect(double a, double b, double c, double d, double lo, double hi, double& root) {
  double flo = cubic(a, b, c, d, lo);
  const double fhi = cubic(a, b, c, d, hi);
  if (flo == 0) {
    root = lo;
    return true;
  }
  if ((flo < 0) == (fhi < 0) && fhi != 0) return false;
  for (int i = 0; i < 60 && hi - lo > 0; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    const double fm = cubic(a, b, c, d, mid);
    if ((fm < 0) == (flo < 0) && fm != 0) {
      lo = mid;
      flo = fm;
    } else {
      hi = mid;
    }
  }
  root = 0.5 * (lo + hi);
  return true;
}

}  // namespace

bool firstCubicRoot(double a, double b, double c, double d, double t0, double t1, double& root) {
  // Extrema of the cubic split [t0, t1] into monotone pieces; each holds at most one root.
  double split[4] = {t0, t1, t1, t1};
  int n = 1;
  const double qa = 3 * a, qb = 2 * b, qc = c;
  if (qa != 0) {
    const double disc = qb * qb - 4 * qa * qc;
    if (disc > 0) {
      const double s = std::sqrt(disc);
      double e1 = (-qb - s) / (2 * qa), e2 = (-qb + s) / (2 * qa);
      if (e1 > e2) std::swap(e1, e2);
      if (e1 > t0 && e1 < t1) split[n++] = e1;
      if (e2 > t0 && e2 < t1) split[n++] = e2;
    }
  } else if (qb != 0) {
    const double e = -qc / qb;
    if (e > t0 && e < t1) split[n++] = e;
  }
  split[n] = t1;
  for (int i = 0; i < n; ++i)
    if (bisect(a, b, c, d, split[i], split[i + 1], root)) return true;
  return false;
}

IsoSurface::IsoSurface(const Volume& volume, float iso_value, int block_cells)
    : volume_(volume), iso_(iso_value), block_(std::max(1, block_cells)) {
  if ((volume.size.array() < 2).any() || volume.data.size() != volume.voxelCount())
    throw std::invalid_argument("iso-surface: volume needs at least 2 voxels per axis");
  const Eigen::Vector3i cells = volume.size.array() - 1;
  blocks_ = (cells.array() + block_ - 1) / block_;
  block_range_.resize(std::size_t(blocks_.prod()));
  for (int bk = 0; bk < blocks_.z(); ++bk)
    for (int bj = 0; bj < blocks_.y(); ++bj)
      for (int bi = 0; bi < blocks_.x(); ++bi) {
        Range r{std::numeric_limits<float>::max(), std::numeric_limits<float>::lowest()};
        for (int k = bk * block_; k <= std::min((bk + 1) * block_, volume.size.z() - 1); ++k)
          for (int j = bj * block_; j <= std::min((bj + 1) * block_, volume.size.y() - 1); ++j)
            for (int i = bi * block_; i <= std::min((bi + 1) * block_, volume.size.x() - 1); ++i) {
              const float v = volume.at(i, j, k);
              r.min = std::min(r.min, v);
              r.max = std::max(r.max, v);
            }
        block_range_[(std::size_t(bk) * blocks_.y() + bj) * blocks_.x() + bi] = r;
      }
}

bool IsoSurface::intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min, double t_max,
                           double& t_hit) const {
  const Eigen::Vector3d hi = (volume_.size.array() - 1).cast<double>();
  double t0 = t_min, t1 = t_max;
  if (!clipToBox(origin, dir, hi, t0, t1)) return false;
  GridWalk walk(origin, dir, t0, block_, blocks_);
  double t = t0;
  while (t <= t1) {
    const double t_exit = std::min(walk.exitT(), t1);
    const Range& r =
        block_range_[(std::size_t(walk.pos.z()) * blocks_.y() + walk.pos.y()) * blocks_.x() + walk.pos.x()];
    if (r.min <= iso_ && r.max >= iso_ && intersectCells(origin, dir, t, t_exit, t_hit)) return true;
    if (!walk.advance()) break;
    t = t_exit;
  }
  return false;
}

bool IsoSurface::intersectCells(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t0, double t1,
                                double& t_hit) const {
  const Eigen::Vector3i cells = volume_.size.array() - 1;
  // Start just inside the segment so that the walk begins in the block's first cell.
  GridWalk walk(origin, dir, t0 + 1e-12 * std::max(1.0, std::abs(t0)), 1.0, cells);
  double t = t0;
  while (t < t1) {
    const double t_exit = std::min(walk.exitT(), t1);
    if (intersectCell(walk.pos, origin, dir, t, t_exit, t_hit)) return true;
    if (!walk.advance()) break;
    t = t_exit;
  }
  return false;
}

bool IsoSurface::intersectCell(const Eigen::Vector3i& cell, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                               double t0, double t1, double& t_hit) const {
  double c[8];
  float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
  for (int n = 0; n < 8; ++n) {
    const float v = volume_.at(cell.x() + (n & 1), cell.y() + ((n >> 1) & 1), cell.z() + (n >> 2));
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    c[n] = double(v) - iso_;
  }
  if (lo > iso_ || hi < iso_) return false;
  // Local coordinate along each axis is linear in t: x(t) = p + q t. The trilinear weights
  // (1 - x) and x are then linear too, and their products give the cubic's coefficients.
  const Eigen::Vector3d p = origin - cell.cast<double>();
  double a = 0, b = 0, cc = 0, d = 0;
  for (int n = 0; n < 8; ++n) {
    double w0[3], w1[3];  // weight = w0 + w1 t per axis
    for (int ax = 0; ax < 3; ++ax) {
      const bool upper = (n >> ax) & 1;
      w0[ax] = upper ? p(ax) : 1.0 - p(ax);
      w1[ax] = upper ? dir(ax) : -dir(ax);
    }
    d += c[n] * w0[0] * w0[1] * w0[2];
    cc += c[n] * (w1[0] * w0[1] * w0[2] + w0[0] * w1[1] * w0[2] + w0[0] * w0[1] * w1[2]);
    b += c[n] * (w1[0] * w1[1] * w0[2] + w1[0] * w0[1] * w1[2] + w0[0] * w1[1] * w1[2]);
    a += c[n] * w1[0] * w1[1] * w1[2];
  }
  return firstCubicRoot(a, b, cc, d, t0, t1, t_hit);
}

Eigen::Vector3d IsoSurface::gradient(const Eigen::Vector3d& index) const {
  const Eigen::Vector3i& n = volume_.size;
  Eigen::Vector3i cell;
  Eigen::Vector3d f;
  for (int a = 0; a < 3; ++a) {
    const double x = std::clamp(index(a), 0.0, double(n(a) - 1));
    cell(a) = std::min(int(x), n(a) - 2);
    f(a) = x - cell(a);
  }
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  for (int m = 0; m < 8; ++m) {
    const int ox = m & 1, oy = (m >> 1) & 1, oz = m >> 2;
    const double v = volume_.at(cell.x() + ox, cell.y() + oy, cell.z() + oz);
    const double wx = ox ? f.x() : 1 - f.x(), wy = oy ? f.y() : 1 - f.y(), wz = oz ? f.z() : 1 - f.z();
    const double dx = ox ? 1 : -1, dy = oy ? 1 : -1, dz = oz ? 1 : -1;
    g += v * Eigen::Vector3d(dx * wy * wz, wx * dy * wz, wx * wy * dz);
  }
  return g;
}

}  // namespace marvis_render
