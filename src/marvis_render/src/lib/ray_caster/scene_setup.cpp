// The ray caster's scene, built once per volume: the padded copy, the values beside their
// central differences, the blocks' value ranges and the occupancy cells; the transfer
// function's tables; the light; and the probes the tests use.
#include "sampling_shared.hpp"
#include "visibility.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace marvis_render {

using namespace ray_cast;

RayCaster::RayCaster(const Volume& volume) : scene_(std::make_unique<RayCastScene>()) {
  if (volume.size.minCoeff() < 2 || volume.data.size() != volume.voxelCount())
    throw std::invalid_argument("RayCaster needs a volume with at least 2 voxels along each axis");
  volume_ = volume;
  volume_.data.clear();
  volume_.data.shrink_to_fit();
  RayCastScene& s = *scene_;
  s.nx = volume.size.x();
  s.ny = volume.size.y();
  s.nz = volume.size.z();
  const int px = s.nx + 2 * kPad, py = s.ny + 2 * kPad, pz = s.nz + 2 * kPad;
  s.sy = px;
  s.sz = std::ptrdiff_t(px) * py;
  s.data.resize(std::size_t(s.sz) * pz);
  auto src = [&](int i, int j, int k) {
    return volume.at(std::clamp(i, 0, s.nx - 1), std::clamp(j, 0, s.ny - 1), std::clamp(k, 0, s.nz - 1));
  };
  for (int k = 0; k < pz; ++k)
    for (int j = 0; j < py; ++j)
      for (int i = 0; i < px; ++i) s.data[k * s.sz + j * s.sy + i] = src(i - kPad, j - kPad, k - kPad);
  const auto mm = std::minmax_element(volume.data.begin(), volume.data.end());
  min_value_ = *mm.first;
  max_value_ = *mm.second;

  // Central differences per voxel (one-sided at the border through the replicated pad).
  s.value_gradient.resize(s.data.size());
  float mag_max = 0;
  for (int k = 0; k < pz; ++k)
    for (int j = 0; j < py; ++j)
      for (int i = 0; i < px; ++i) {
        const std::ptrdiff_t c = k * s.sz + j * s.sy + i;
        float* vg = s.value_gradient[c].v;
        vg[0] = s.data[c];
        vg[1] = vg[2] = vg[3] = 0;
        if (i == 0 || j == 0 || k == 0 || i == px - 1 || j == py - 1 || k == pz - 1) continue;
        vg[1] = 0.5f * (s.data[c + 1] - s.data[c - 1]);
        vg[2] = 0.5f * (s.data[c + s.sy] - s.data[c - s.sy]);
        vg[3] = 0.5f * (s.data[c + s.sz] - s.data[c - s.sz]);
        mag_max = std::max(mag_max, vg[1] * vg[1] + vg[2] * vg[2] + vg[3] * vg[3]);
      }
  s.gradient_max = mag_max > 0 ? std::sqrt(mag_max) : 1.0f;

  // Blocks of 8^3 cells; ranges over the voxels any filter tap of those cells reads.
  s.bx = (s.nx - 1) / kBlock + 1;
  s.by = (s.ny - 1) / kBlock + 1;
  s.bz = (s.nz - 1) / kBlock + 1;
  const std::size_t blocks = std::size_t(s.bx) * s.by * s.bz;
  s.block_min.assign(blocks, kInf);
  s.block_max.assign(blocks, -kInf);
  for (int bk = 0; bk < s.bz; ++bk)
    for (int bj = 0; bj < s.by; ++bj)
      for (int bi = 0; bi < s.bx; ++bi) {
        float lo = kInf, hi = -kInf;
        for (int k = bk * kBlock - 1; k <= bk * kBlock + kBlock + 2; ++k)
          for (int j = bj * kBlock - 1; j <= bj * kBlock + kBlock + 2; ++j)
            for (int i = bi * kBlock - 1; i <= bi * kBlock + kBlock + 2; ++i) {
              const float v = src(i, j, k);
              lo = std::min(lo, v);
              hi = std::max(hi, v);
            }
        const std::size_t b = (std::size_t(bk) * s.by + bj) * s.bx + bi;
        s.block_min[b] = lo;
        s.block_max[b] = hi;
      }
  s.block_distance.assign(blocks, 0);
  constexpr int kCell = 1 << kCellShift;
  s.cx = (px + kCell - 1) / kCell;
  s.cy = (py + kCell - 1) / kCell;
  s.cz = (pz + kCell - 1) / kCell;
  computeCellRanges(s, px, py, pz, 0, 1, s.cells_trilinear);
  computeCellRanges(s, px, py, pz, 1, 3, s.cells_tricubic);
  s.cell_visible.assign((std::size_t(s.cx) * s.cy * s.cz + 63) / 64, ~std::uint64_t(0));
}

RayCaster::~RayCaster() = default;  // here, where RayCastScene is complete

void RayCaster::setTransferFunction(const TransferFunction& tf) {
  tf_ = tf.absolute(min_value_, max_value_);
  tf_set_ = true;
  ++tf_version_;
}

void RayCaster::setLight(const SceneLight& light) {
  if (light.irradiance.size() != std::size_t(SceneLight::kMapSize * SceneLight::kMapSize) ||
      !(light.quadratic.empty() || light.quadratic.size() == 9))
    throw std::invalid_argument("SceneLight without an irradiance table");
  scene_->light = light;
}

void RayCaster::prepareTables(const RenderOptions& o) {
  if (!tf_set_) throw std::logic_error("RayCaster::render before setTransferFunction");
  const bool preint = o.pre_integrated && o.mode != RenderMode::Mip && o.mode != RenderMode::IsoSurface;
  if (tables_version_ == tf_version_ && tables_step_ == o.step_mm && (tables_preint_ || !preint)) return;
  // 1024 entries (16 KiB) stay in the L1 cache; 4 HU apart over a CT range of 4000 HU.
  scene_->tables = buildTfTables(tf_, min_value_, max_value_, o.step_mm, 1024, preint ? 256 : 0);
  tables_version_ = tf_version_;
  tables_step_ = o.step_mm;
  tables_preint_ = preint;
}

float RayCaster::sampleTrilinear(const Eigen::Vector3f& index) const {
  return trilinear(*scene_, index.x() + kPad, index.y() + kPad, index.z() + kPad);
}

float RayCaster::sampleTricubic(const Eigen::Vector3f& index) const {
  return tricubic(*scene_, index.x() + kPad, index.y() + kPad, index.z() + kPad);
}

Eigen::Vector3f RayCaster::centralDifferenceGradient(const Eigen::Vector3f& index) const {
  const Vec3 g = centralDifferenceAt<false>(*scene_, index.x() + kPad, index.y() + kPad, index.z() + kPad);
  return {g.x, g.y, g.z};
}

Eigen::Vector3f RayCaster::precomputedGradient(const Eigen::Vector3f& index) const {
  const Vec3 g = precomputedGradientAt(*scene_, index.x() + kPad, index.y() + kPad, index.z() + kPad);
  return {g.x, g.y, g.z};
}

}  // namespace marvis_render
