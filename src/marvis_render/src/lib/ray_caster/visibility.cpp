// Which parts of the volume a transfer function or an iso-value makes visible: the blocks'
// distance field for empty-space skipping, the exposed occupancy cells that bound where rays
// start, and the per-cell value ranges behind both. Rebuilt when the mode or the transfer
// function changes, not per frame.
#include "visibility.hpp"

#include <algorithm>
#include <cmath>

namespace marvis_render::ray_cast {

// Runs of consecutive transparent entries in the 1-D table (anyVisible's sense).
int transparentRuns(const TfTables& t) {
  int runs = 0;
  bool in_run = false;
  for (std::size_t i = 0; i + 1 < t.opacity_prefix.size(); ++i) {
    const bool transparent = t.opacity_prefix[i + 1] == t.opacity_prefix[i];
    runs += transparent && !in_run;
    in_run = transparent;
  }
  return runs;
}

// Chebyshev distance (in blocks) to the nearest visible block, capped: d = 0 visible.
void computeBlockDistance(RayCastScene& s, const std::vector<std::uint8_t>& visible) {
  constexpr std::uint8_t kCap = 16, kUnset = 255;
  auto& dist = s.block_distance;
  for (std::size_t b = 0; b < visible.size(); ++b) dist[b] = visible[b] ? 0 : kUnset;
  for (std::uint8_t level = 1; level < kCap; ++level) {
    bool changed = false;
    for (int k = 0; k < s.bz; ++k)
      for (int j = 0; j < s.by; ++j)
        for (int i = 0; i < s.bx; ++i) {
          std::uint8_t& d = dist[(std::size_t(k) * s.by + j) * s.bx + i];
          if (d != kUnset) continue;
          for (int dk = -1; dk <= 1 && d == kUnset; ++dk)
            for (int dj = -1; dj <= 1 && d == kUnset; ++dj)
              for (int di = -1; di <= 1; ++di) {
                const int a = i + di, b = j + dj, c = k + dk;
                if (a < 0 || b < 0 || c < 0 || a >= s.bx || b >= s.by || c >= s.bz) continue;
                if (dist[(std::size_t(c) * s.by + b) * s.bx + a] == level - 1) {
                  d = level;
                  changed = true;
                  break;
                }
              }
        }
    if (!changed) break;
  }
  for (std::uint8_t& d : dist)
    if (d == kUnset) d = kCap;  // farther than the cap: at least kCap
  // Rays are clipped to the visible blocks' box: outside it every sample is transparent.
  int lo[3] = {s.bx, s.by, s.bz}, hi[3] = {-1, -1, -1};
  for (int k = 0; k < s.bz; ++k)
    for (int j = 0; j < s.by; ++j)
      for (int i = 0; i < s.bx; ++i)
        if (visible[(std::size_t(k) * s.by + j) * s.bx + i]) {
          const int b[3] = {i, j, k};
          for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], b[a]);
            hi[a] = std::max(hi[a], b[a]);
          }
        }
  s.any_visible = hi[0] >= 0;
  for (int a = 0; a < 3; ++a) {
    s.visible_lo[a] = float(kPad + lo[a] * kBlock);
    s.visible_hi[a] = float(kPad + (hi[a] + 1) * kBlock);
  }
}

// The visible cells with a face on an invisible cell or the volume's border, clipped to the
// volume's box (padded index [kPad, kPad + n - 1] per axis).
void findExposedCells(RayCastScene& s) {
  constexpr int kCell = 1 << kCellShift;
  const float box_hi[3] = {float(kPad + s.nx - 1), float(kPad + s.ny - 1), float(kPad + s.nz - 1)};
  const int n[3] = {s.cx, s.cy, s.cz};
  // A cell counts as visible when its bit is set and it overlaps the box.
  auto visible = [&](const int c[3]) {
    for (int a = 0; a < 3; ++a)
      if (c[a] < 0 || c[a] >= n[a] || float((c[a] + 1) * kCell) <= float(kPad) || float(c[a] * kCell) > box_hi[a])
        return false;
    const std::size_t i = (std::size_t(c[2]) * s.cy + c[1]) * s.cx + c[0];
    return ((s.cell_visible[i >> 6] >> (i & 63)) & 1u) != 0;
  };
  s.exposed_cells.clear();
  for (int k = 0; k < s.cz; ++k)
    for (int j = 0; j < s.cy; ++j)
      for (int i = 0; i < s.cx; ++i) {
        const int c[3] = {i, j, k};
        if (!visible(c)) continue;
        RayCastScene::ExposedCell e{};
        for (int a = 0; a < 3; ++a) {
          int below[3] = {i, j, k}, above[3] = {i, j, k};
          --below[a];
          ++above[a];
          if (!visible(below)) e.faces |= std::uint8_t(1u << (2 * a));
          if (!visible(above)) e.faces |= std::uint8_t(2u << (2 * a));
          e.lo[a] = std::max(float(c[a] * kCell), float(kPad));
          e.hi[a] = std::min(float((c[a] + 1) * kCell), box_hi[a]);
        }
        if (e.faces) s.exposed_cells.push_back(e);
      }
}

// Value range over the filter taps of every occupancy cell: cell c holds the samples whose
// integer part lies in [4c, 4c + 3]; trilinear taps reach one voxel further, tri-cubic taps
// one below and three above (`below`, `above`). Separable windowed min/max, axis by axis.
void computeCellRanges(const RayCastScene& s, int px, int py, int pz, int below, int above,
                       RayCastScene::CellRanges& out) {
  constexpr int kCell = 1 << kCellShift;
  auto window = [&](int c, int n, int& lo, int& hi) {
    lo = std::max(0, c * kCell - below);
    hi = std::min(n - 1, c * kCell + kCell - 1 + above);
  };
  std::vector<float> min_x(std::size_t(s.cx) * py * pz), max_x(min_x.size());
  for (int k = 0; k < pz; ++k)
    for (int j = 0; j < py; ++j) {
      const float* row = s.data.data() + k * s.sz + j * s.sy;
      for (int c = 0; c < s.cx; ++c) {
        int lo, hi;
        window(c, px, lo, hi);
        const auto mm = std::minmax_element(row + lo, row + hi + 1);
        const std::size_t o = (std::size_t(k) * py + j) * s.cx + c;
        min_x[o] = *mm.first;
        max_x[o] = *mm.second;
      }
    }
  std::vector<float> min_y(std::size_t(s.cx) * s.cy * pz), max_y(min_y.size());
  for (int k = 0; k < pz; ++k)
    for (int c = 0; c < s.cy; ++c) {
      int lo, hi;
      window(c, py, lo, hi);
      for (int i = 0; i < s.cx; ++i) {
        float mn = kInf, mx = -kInf;
        for (int j = lo; j <= hi; ++j) {
          const std::size_t o = (std::size_t(k) * py + j) * s.cx + i;
          mn = std::min(mn, min_x[o]);
          mx = std::max(mx, max_x[o]);
        }
        min_y[(std::size_t(k) * s.cy + c) * s.cx + i] = mn;
        max_y[(std::size_t(k) * s.cy + c) * s.cx + i] = mx;
      }
    }
  const std::size_t cells = std::size_t(s.cx) * s.cy * s.cz;
  out.min.assign(cells, kInf);
  out.max.assign(cells, -kInf);
  for (int c = 0; c < s.cz; ++c) {
    int lo, hi;
    window(c, pz, lo, hi);
    for (int k = lo; k <= hi; ++k)
      for (std::size_t ij = 0; ij < std::size_t(s.cx) * s.cy; ++ij) {
        const std::size_t o = std::size_t(c) * s.cx * s.cy + ij, in = std::size_t(k) * s.cx * s.cy + ij;
        out.min[o] = std::min(out.min[o], min_y[in]);
        out.max[o] = std::max(out.max[o], max_y[in]);
      }
  }
}

}  // namespace marvis_render::ray_cast
