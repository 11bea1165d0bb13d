#include "marvis_render/skin_surface.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <unordered_map>

namespace marvis_render {
namespace {

using Mask = std::vector<std::uint8_t>;

struct Grid {
  int nx, ny, nz;
  std::size_t index(int i, int j, int k) const { return (std::size_t(k) * ny + j) * nx + i; }
  std::size_t count() const { return std::size_t(nx) * ny * nz; }
};

// Sliding minimum (erode = true) or maximum over +-r along one axis; outside the grid the
// mask reads `outside`.
Mask slide(const Mask& in, const Grid& g, int axis, int r, bool erode, std::uint8_t outside) {
  Mask out(in.size());
  const int n[3] = {g.nx, g.ny, g.nz};
  const std::size_t stride[3] = {1, std::size_t(g.nx), std::size_t(g.nx) * g.ny};
  const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
  for (int u = 0; u < n[a1]; ++u)
    for (int w = 0; w < n[a2]; ++w) {
      const std::size_t base = u * stride[a1] + w * stride[a2];
      for (int c = 0; c < n[axis]; ++c) {
        std::uint8_t value = erode ? 1 : 0;
        for (int d = -r; d <= r; ++d) {
          const int e = c + d;
          const std::uint8_t x = e < 0 || e >= n[axis] ? outside : in[base + e * stride[axis]];
          value = erode ? std::min(value, x) : std::max(value, x);
        }
        out[base + c * stride[axis]] = value;
      }
    }
  return out;
}

Mask cubeFilter(Mask m, const Grid& g, int r, bool erode, std::uint8_t outside) {
  for (int axis = 0; axis < 3; ++axis) m = slide(m, g, axis, r, erode, outside);
  return m;
}

// Air connected to the grid's border through `passable` voxels (6-connected).
Mask floodFromBorder(const Mask& passable, const Grid& g) {
  Mask reached(passable.size(), 0);
  std::vector<std::size_t> queue;
  auto push = [&](int i, int j, int k) {
    const std::size_t id = g.index(i, j, k);
    if (passable[id] && !reached[id]) {
      reached[id] = 1;
      queue.push_back(id);
    }
  };
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i)
        if (i == 0 || j == 0 || k == 0 || i == g.nx - 1 || j == g.ny - 1 || k == g.nz - 1) push(i, j, k);
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const std::size_t id = queue[head];
    const int i = int(id % g.nx), j = int(id / g.nx % g.ny), k = int(id / (std::size_t(g.nx) * g.ny));
    if (i > 0) push(i - 1, j, k);
    if (i + 1 < g.nx) push(i + 1, j, k);
    if (j > 0) push(i, j - 1, k);
    if (j + 1 < g.ny) push(i, j + 1, k);
    if (k > 0) push(i, j, k - 1);
    if (k + 1 < g.nz) push(i, j, k + 1);
  }
  return reached;
}

// Central-difference gradient per index unit (one-sided at the border).
Eigen::Vector3f voxelGradient(const Volume& v, int i, int j, int k) {
  const int c[3] = {i, j, k};
  Eigen::Vector3f g;
  for (int a = 0; a < 3; ++a) {
    int lo[3] = {i, j, k}, hi[3] = {i, j, k};
    lo[a] = std::max(0, c[a] - 1);
    hi[a] = std::min(v.size[a] - 1, c[a] + 1);
    g[a] = (v.at(hi[0], hi[1], hi[2]) - v.at(lo[0], lo[1], lo[2])) / float(std::max(1, hi[a] - lo[a]));
  }
  return g;
}

}  // namespace

OrientedPoints extractSkinSurface(const Volume& v, const SkinSurfaceParams& params) {
  if (v.size.minCoeff() < 2 || v.data.size() != v.voxelCount())
    throw std::invalid_argument("extractSkinSurface: the volume needs at least 2 voxels along each axis");
  if (!std::isfinite(params.iso_value)) throw std::invalid_argument("extractSkinSurface: the iso-value is not finite");
  if (params.closing_voxels < 0) throw std::invalid_argument("extractSkinSurface: closing_voxels must be >= 0");
  const Grid g{v.size.x(), v.size.y(), v.size.z()};
  const float iso = params.iso_value;
  Mask air(g.count());
  for (std::size_t n = 0; n < air.size(); ++n) air[n] = v.data[n] < iso;
  // The outside: air at least r voxels from tissue, flooded from the border, grown back by r.
  const int r = params.closing_voxels;
  const Mask deep = r > 0 ? cubeFilter(air, g, r, true, 1) : air;
  Mask outside = floodFromBorder(deep, g);
  if (r > 0) {
    outside = cubeFilter(outside, g, r, false, 0);
    for (std::size_t n = 0; n < outside.size(); ++n) outside[n] &= air[n];
  }

  const Eigen::Matrix3d M = v.direction * v.spacing.asDiagonal();  // index -> physical mm
  const Eigen::Matrix3f normal_map = M.inverse().transpose().cast<float>();
  const Eigen::Matrix3f Mf = M.cast<float>();
  const Eigen::Vector3f origin = v.origin.cast<float>();
  OrientedPoints out;
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const std::size_t id = g.index(i, j, k);
        const int next[3][3] = {{i + 1, j, k}, {i, j + 1, k}, {i, j, k + 1}};
        for (int a = 0; a < 3; ++a) {
          const int* q = next[a];
          if (q[a] >= v.size[a]) continue;
          const std::size_t nid = g.index(q[0], q[1], q[2]);
          if (air[id] == air[nid]) continue;
          if (!(air[id] ? outside[id] : outside[nid])) continue;  // a cavity's wall, not the skin
          const float f0 = v.data[id], f1 = v.data[nid];
          const float t = (iso - f0) / (f1 - f0);
          Eigen::Vector3f index{float(i), float(j), float(k)};
          index[a] += t;
          const Eigen::Vector3f grad = (1 - t) * voxelGradient(v, i, j, k) + t * voxelGradient(v, q[0], q[1], q[2]);
          Eigen::Vector3f n = -(normal_map * grad);  // towards the air
          if (!(n.norm() > 0)) continue;
          out.points.push_back((origin + Mf * index) * 1e-3f);
          out.normals.push_back(n.normalized());
        }
      }
  if (params.min_spacing_mm > 0) return voxelSubsample(out, params.min_spacing_mm * 1e-3f);
  return out;
}

OrientedPoints voxelSubsample(const OrientedPoints& in, float cell) {
  if (!(cell > 0)) return in;
  std::unordered_map<std::uint64_t, std::size_t> taken;
  taken.reserve(in.size());
  OrientedPoints out;
  for (std::size_t n = 0; n < in.size(); ++n) {
    const Eigen::Vector3f c = in.points[n] / cell;
    const auto key = [](float x) { return std::uint64_t(std::int64_t(std::floor(x)) + (1 << 20)) & 0x1fffff; };
    const std::uint64_t id = key(c.x()) | key(c.y()) << 21 | key(c.z()) << 42;
    if (!taken.emplace(id, n).second) continue;
    out.points.push_back(in.points[n]);
    out.normals.push_back(in.normals[n]);
  }
  return out;
}

}  // namespace marvis_render
