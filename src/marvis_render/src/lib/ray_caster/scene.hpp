// The ray caster's scene: the padded volume copies and the visibility structures every kernel
// reads, built once per volume (scene_setup.cpp) and per transfer function or mode
// (visibility.cpp). Internal to marvis_render's ray caster, as InfiniTAM keeps its scene
// types beside the engines that use them.
#pragma once

#include "marvis_render/ray_caster.hpp"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <new>
#include <vector>

#include <sys/mman.h>

namespace marvis_render::ray_cast {

constexpr float kInf = std::numeric_limits<float>::infinity();

// ---------------------------------------------------------------------------------------
// The scene every kernel reads. Positions inside kernels are *padded* index coordinates
// (index + kPad), so that they are never negative (truncation is floor) and every tap of the
// tri-cubic filter lies inside the replicated border.
constexpr int kPad = 3;  // tri-cubic taps of a central difference reach 3 voxels out
constexpr int kBlock = 8;
constexpr int kCellShift = 2;  // occupancy cells of 4^3 voxels, over the padded grid

// Allocator for the large volume copies: 2 MiB-aligned and advised onto transparent huge
// pages, because rays stepping across slices touch a new 4 KiB page at almost every sample
// and the TLB misses cost as much as the cache misses.
template <class T>
struct HugePageAllocator {
  using value_type = T;
  HugePageAllocator() = default;
  template <class U>
  HugePageAllocator(const HugePageAllocator<U>&) {}
  T* allocate(std::size_t n) {
    constexpr std::size_t kHuge = std::size_t(1) << 21;
    const std::size_t bytes = (n * sizeof(T) + kHuge - 1) / kHuge * kHuge;
    void* p = std::aligned_alloc(kHuge, bytes);
    if (!p) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
    madvise(p, bytes, MADV_HUGEPAGE);  // advice only: without huge pages it still works
#endif
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t) { std::free(p); }
  template <class U>
  bool operator==(const HugePageAllocator<U>&) const {
    return true;
  }
  template <class U>
  bool operator!=(const HugePageAllocator<U>&) const {
    return false;
  }
};
template <class T>
using HugeVector = std::vector<T, HugePageAllocator<T>>;

// A voxel's value and its central differences (per index unit) side by side, so that a lit
// sample reads its value and gradient from the same cache lines, four lanes at a time.
struct alignas(16) ValueGradient {
  float v[4];  // value, d/di, d/dj, d/dk
};

struct RayCastScene {
  int nx = 0, ny = 0, nz = 0;                // voxels, unpadded
  std::ptrdiff_t sy = 0, sz = 0;             // padded strides
  HugeVector<float> data;                    // padded values
  HugeVector<ValueGradient> value_gradient;  // padded values and central differences
  float gradient_max = 1;                    // largest magnitude (context-preserving normalisation)
  int bx = 0, by = 0, bz = 0;                // blocks
  std::vector<float> block_min, block_max;   // over each block's cells, dilated by one voxel
  std::vector<std::uint8_t> block_distance;  // 0: visible; d: no visible block within d - 1 (Chebyshev)
  float visible_lo[3] = {0, 0, 0}, visible_hi[3] = {0, 0, 0};  // box of the visible blocks (padded index)
  bool any_visible = true;
  // Visible occupancy cells with a face on invisible space or the volume's border: a ray
  // reaches its first visible sample through one of their faces, so their distances bound
  // where rays start.
  struct ExposedCell {
    float lo[3], hi[3];  // padded index box, within the volume's box
    std::uint8_t faces;  // bit 2a: the low face on axis a is exposed, bit 2a + 1 the high face
  };
  std::vector<ExposedCell> exposed_cells;
  // Occupancy cells: a bit per 4^3-voxel cell of the padded grid, set where a sample in the
  // cell can be visible (its filter taps' value range against the transfer function or the
  // iso-value); their exposed faces bound where rays start.
  int cx = 0, cy = 0, cz = 0;
  struct CellRanges {
    std::vector<float> min, max;  // over the filter taps of every sample in the cell
  };
  CellRanges cells_trilinear, cells_tricubic;
  std::vector<std::uint64_t> cell_visible;
  // The same per padded voxel (the integer part of a sample's position), in the layout of
  // `data`: one bit test replaces the fetch and lookup of a transparent sample. Finer than the
  // cells, it also spares the transparent samples just in front of a surface (with the ray
  // set-up's early exit: DVR 14 %, lit DVR 6 % faster than the cells' bits, interleaved A/B
  // on the 256^3 head).
  HugeVector<std::uint64_t> voxel_visible;
  std::vector<float> ray_start;  // per frame: FrameSetup::ray_start
  TfTables tables;
  SceneLight light = SceneLight::headlight();
};

}  // namespace marvis_render::ray_cast
