// Which parts of the volume the transfer function or the iso-value makes visible (see
// visibility.cpp); computeVoxelVisibility is a template over the visibility test of a value
// range, so that the per-voxel test inlines.
#pragma once

#include "scene.hpp"

#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <vector>

namespace marvis_render::ray_cast {

// Runs of consecutive transparent entries in the 1-D table (anyVisible's sense).
int transparentRuns(const TfTables& t);
// Chebyshev distance (in blocks) to the nearest visible block, capped: d = 0 visible.
void computeBlockDistance(RayCastScene& s, const std::vector<std::uint8_t>& visible);
// The visible occupancy cells with a face on invisible space or the volume's border.
void findExposedCells(RayCastScene& s);
// Value ranges over every cell's filter taps (`below` and `above` voxels around it).
void computeCellRanges(const RayCastScene& s, int px, int py, int pz, int below, int above,
                       RayCastScene::CellRanges& out);

// Per padded voxel i (per axis), whether a value over voxels [i - reach, i + 1 + reach] can
// be visible: `visible(lo, hi)` on their range. Separable min/max over each z-slice, then
// across a ring of slices; each thread takes a slab of slices.
template <class Visible>
void computeVoxelVisibility(RayCastScene& s, int reach, Visible visible) {
  const int px = s.nx + 2 * kPad, py = s.ny + 2 * kPad, pz = s.nz + 2 * kPad;
  const int width = 2 * reach + 2;  // voxels per axis in a window
  s.voxel_visible.assign((s.data.size() + 63) / 64, 0);
  auto window = [&](int i, int n, int& lo, int& hi) {
    lo = std::max(0, i - reach);
    hi = std::min(n - 1, i + 1 + reach);
  };
  // Range over a slice's x and y windows into min/max (px * py each).
  auto slice_ranges = [&](int k, std::vector<float>& row_min, std::vector<float>& row_max, float* min, float* max) {
    for (int j = 0; j < py; ++j) {
      const float* v = s.data.data() + k * s.sz + j * s.sy;
      for (int i = 0; i < px; ++i) {
        int lo, hi;
        window(i, px, lo, hi);
        float a = v[lo], b = v[lo];
        for (int q = lo + 1; q <= hi; ++q) {
          a = std::min(a, v[q]);
          b = std::max(b, v[q]);
        }
        row_min[std::size_t(j) * px + i] = a;
        row_max[std::size_t(j) * px + i] = b;
      }
    }
    for (int j = 0; j < py; ++j) {
      int lo, hi;
      window(j, py, lo, hi);
      float* mn = min + std::size_t(j) * px;
      float* mx = max + std::size_t(j) * px;
      std::copy_n(row_min.data() + std::size_t(lo) * px, px, mn);
      std::copy_n(row_max.data() + std::size_t(lo) * px, px, mx);
      for (int q = lo + 1; q <= hi; ++q)
        for (int i = 0; i < px; ++i) {
          mn[i] = std::min(mn[i], row_min[std::size_t(q) * px + i]);
          mx[i] = std::max(mx[i], row_max[std::size_t(q) * px + i]);
        }
    }
  };
  auto run = [&](int k_begin, int k_end) {
    const std::size_t area = std::size_t(px) * py;
    std::vector<float> row_min(area), row_max(area), ring_min(area * width), ring_max(area * width);
    std::vector<float> mn(px), mx(px);
    int ring_next = -1;  // next slice to enter the ring
    for (int k = k_begin; k < k_end; ++k) {
      int lo, hi;
      window(k, pz, lo, hi);
      for (ring_next = std::max(ring_next, lo); ring_next <= hi; ++ring_next) {
        const std::size_t slot = std::size_t(ring_next % width) * area;
        slice_ranges(ring_next, row_min, row_max, ring_min.data() + slot, ring_max.data() + slot);
      }
      for (int j = 0; j < py; ++j) {
        const std::size_t row = std::size_t(j) * px;
        std::copy_n(ring_min.data() + std::size_t(lo % width) * area + row, px, mn.data());
        std::copy_n(ring_max.data() + std::size_t(lo % width) * area + row, px, mx.data());
        for (int q = lo + 1; q <= hi; ++q) {
          const float* a = ring_min.data() + std::size_t(q % width) * area + row;
          const float* b = ring_max.data() + std::size_t(q % width) * area + row;
          for (int i = 0; i < px; ++i) {
            mn[i] = std::min(mn[i], a[i]);
            mx[i] = std::max(mx[i], b[i]);
          }
        }
        // Bits of the row; a word shared with another thread's first or last row is or-ed
        // atomically.
        const std::size_t first = std::size_t(k) * s.sz + std::size_t(j) * s.sy;
        std::uint64_t word = 0;
        std::size_t word_index = first >> 6;
        for (int i = 0; i < px; ++i) {
          const std::size_t c = first + i;
          if ((c >> 6) != word_index) {
            if (word) __atomic_fetch_or(&s.voxel_visible[word_index], word, __ATOMIC_RELAXED);
            word = 0;
            word_index = c >> 6;
          }
          if (visible(mn[i], mx[i])) word |= std::uint64_t(1) << (c & 63);
        }
        if (word) __atomic_fetch_or(&s.voxel_visible[word_index], word, __ATOMIC_RELAXED);
      }
    }
  };
  // Slabs of slices, one per thread; a word shared by two slabs' rows is or-ed atomically.
#pragma omp parallel
  {
    const int t = omp_get_thread_num(), n = omp_get_num_threads();
    run(pz * t / n, pz * (t + 1) / n);
  }
}

}  // namespace marvis_render::ray_cast
