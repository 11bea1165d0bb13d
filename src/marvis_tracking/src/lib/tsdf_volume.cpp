#include "marvis_tracking/tsdf_volume.hpp"

#include "marvis_msgs/atomic_file.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <stdexcept>

namespace marvis_tracking {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr char kMagic[8] = {'M', 'V', 'T', 'S', 'D', 'F', '0', '2'};       // 16-bit voxels
constexpr char kMagicFloat[8] = {'M', 'V', 'T', 'S', 'D', 'F', '0', '1'};  // float voxels, read only

// Inlined into castSpan's x86-64-v3 clone too: GCC's flatten does not inline a plain function
// into a clone built for another -march.
#if defined(__GNUC__)
#define MARVIS_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define MARVIS_ALWAYS_INLINE inline
#endif

static_assert(kBlockSide == 8, "block and voxel indices by shifts and masks");
static_assert(sizeof(TsdfVoxel) == 4, "voxels are stored and saved as 4 bytes");
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "integration reads a voxel as weight << 16 | sdf_q");
int voxelInBlock(int x, int y, int z) { return (z * kBlockSide + y) * kBlockSide + x; }

// Floor without a libm call (baseline x86-64 has no rounding instruction).
inline int fastFloor(float x) {
  const int i = int(x);
  return i - (x < float(i));
}

// Depth at a sub-pixel position: bilinear where the four pixels hold depth within mu of
// each other (the voxel's own ray, not its pixel centre's: at a slanted surface the
// difference is a millimetre), else the nearest pixel's.
inline float depthAt(const cv::Mat& depth, float uf, float vf, float mu) {
  const int u0 = fastFloor(uf), v0 = fastFloor(vf);
  if (u0 < 0 || v0 < 0 || u0 + 1 >= depth.cols || v0 + 1 >= depth.rows) {
    const int u = int(std::lround(uf)), v = int(std::lround(vf));
    if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) return 0.f;
    return depth.ptr<float>(v)[u];
  }
  const float* r0 = depth.ptr<float>(v0);
  const float* r1 = depth.ptr<float>(v0 + 1);
  const float a = r0[u0], b = r0[u0 + 1], c = r1[u0], d = r1[u0 + 1];
  const float au = uf - float(u0), av = vf - float(v0);
  if (a > 0 && b > 0 && c > 0 && d > 0 &&
      std::max(std::max(a, b), std::max(c, d)) - std::min(std::min(a, b), std::min(c, d)) < mu)
    return (a + au * (b - a)) * (1.f - av) + (c + au * (d - c)) * av;
  const float nearest[4] = {a, b, c, d};
  return nearest[(av >= 0.5f ? 2 : 0) + (au >= 0.5f ? 1 : 0)];
}

}  // namespace

TsdfVolume::TsdfVolume(const TsdfParams& params) : params_(params) {
  if (params.resolution < kBlockSide || params.size_m.minCoeff() <= 0 || params.truncation_voxels < 1 ||
      params.max_weight < 1 || params.max_weight > 65535 || params.allocation_stride < 1)
    throw std::invalid_argument(
        "TsdfVolume: resolution >= 8, positive size, truncation >= 1 voxel, max_weight in [1, 65535]");
  voxel_size_ = params.size_m.minCoeff() / params.resolution;
  double slots = 1;
  for (int a = 0; a < 3; ++a) {
    const double blocks = std::ceil(double(params.size_m[a]) / voxel_size_ / kBlockSide - 1e-4);
    slots *= blocks;
    // The dense block index costs 4 bytes a slot: a box far longer than its shortest side at a
    // fine resolution (a corrupt file's header) would take gigabytes.
    if (!(slots <= double(kMaxBlockSlots)))
      throw std::invalid_argument("TsdfVolume: a " + std::to_string(params.size_m.x()) + " x " +
                                  std::to_string(params.size_m.y()) + " x " + std::to_string(params.size_m.z()) +
                                  " m box at resolution " + std::to_string(params.resolution) + " needs more than " +
                                  std::to_string(kMaxBlockSlots) + " blocks");
    block_dims_[a] = int(blocks);
    voxel_dims_[a] = int(blocks) * kBlockSide;
  }
  origin_ = -0.5f * voxel_dims_.cast<float>() * voxel_size_;
  slot_to_block_.assign(std::size_t(block_dims_.prod()), -1);
  blocks_.reserve(4096);
  clear();
}

void TsdfVolume::clear() {
  std::fill(slot_to_block_.begin(), slot_to_block_.end(), -1);
  blocks_.clear();
  block_coords_.clear();
  block_seen_.clear();
  visible_.clear();
  frame_ = 0;
  used_min_ = block_dims_;
  used_max_ = Eigen::Vector3i::Constant(-1);
}

std::size_t TsdfVolume::memoryBytes() const {
  return slot_to_block_.size() * sizeof(int32_t) +
         blocks_.capacity() * (sizeof(TsdfBlock) + sizeof(Eigen::Vector3i) + sizeof(uint32_t));
}

int32_t TsdfVolume::allocate(int bx, int by, int bz) {
  int32_t& slot = slot_to_block_[std::size_t(blockSlot(bx, by, bz))];
  if (slot < 0) {
    slot = int32_t(blocks_.size());
    blocks_.emplace_back();
    block_coords_.emplace_back(bx, by, bz);
    block_seen_.push_back(0);
    used_min_ = used_min_.cwiseMin(Eigen::Vector3i(bx, by, bz));
    used_max_ = used_max_.cwiseMax(Eigen::Vector3i(bx, by, bz));
  }
  return slot;
}

const TsdfVoxel* TsdfVolume::voxel(const Eigen::Vector3i& i) const {
  if ((i.array() < 0).any() || (i.array() >= voxel_dims_.array()).any()) return nullptr;
  const int32_t b = slot_to_block_[std::size_t(blockSlot(i.x() / kBlockSide, i.y() / kBlockSide, i.z() / kBlockSide))];
  if (b < 0) return nullptr;
  return &blocks_[std::size_t(b)].voxels[voxelInBlock(i.x() % kBlockSide, i.y() % kBlockSide, i.z() % kBlockSide)];
}

// Every block within mu of a measured surface point, along the viewing ray: the band that
// the measurement updates (KinectFusion does not carve free space beyond the band). The rays
// are marched in parallel, each thread over its own rows, collecting block slots; the
// allocation then takes them in row order, as one thread would.
void TsdfVolume::allocateAlongRays(const cv::Mat& depth, const PinholeCameraf& K, const Eigen::Isometry3f& T) {
  const Eigen::Isometry3f model_from_camera = T.inverse();
  const float mu = truncation(), block_m = voxel_size_ * kBlockSide;
  const float inv_block = 1.0f / block_m;
  const int stride = params_.allocation_stride;
  const int sampled_rows = (depth.rows + stride - 1) / stride;
  const std::size_t max_threads = std::size_t(omp_get_max_threads());
  std::vector<std::vector<int>> touched(max_threads);
#pragma omp parallel
  {
    const int thread = omp_get_thread_num(), threads = omp_get_num_threads();
    std::vector<int>& slots = touched[std::size_t(thread)];
    // Neighbouring rays cross the same blocks: a small cache of recent slots drops most repeats.
    int recent[256];
    std::fill_n(recent, 256, -1);
    for (int r = sampled_rows * thread / threads; r < sampled_rows * (thread + 1) / threads; ++r) {
      const int v = r * stride;
      const float* row = depth.ptr<float>(v);
      for (int u = 0; u < depth.cols; u += stride) {
        const float z = row[u];
        if (!(z > 0)) continue;
        const Eigen::Vector3f ray((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.f);
        const float ray_len = ray.norm();
        // March the band [d - mu, d + mu] (along the ray) in half-block steps.
        const float z_lo = z - mu / ray_len, z_hi = z + mu / ray_len, dz = 0.5f * block_m / ray_len;
        for (float zz = z_lo; zz <= z_hi + 1e-6f; zz += dz) {
          const Eigen::Vector3f p = model_from_camera * (ray * zz);
          const Eigen::Vector3f g = (p - origin_) * inv_block;
          const int bx = fastFloor(g.x()), by = fastFloor(g.y()), bz = fastFloor(g.z());
          if (bx < 0 || by < 0 || bz < 0 || bx >= block_dims_.x() || by >= block_dims_.y() || bz >= block_dims_.z())
            continue;
          const int slot = blockSlot(bx, by, bz);
          int& cached = recent[(uint32_t(slot) * 2654435761u) >> 24];
          if (cached != slot) {
            cached = slot;
            slots.push_back(slot);
          }
        }
      }
    }
  }
  ++frame_;
  visible_.clear();
  const int per_layer = block_dims_.x() * block_dims_.y();
  for (const std::vector<int>& slots : touched)
    for (const int slot : slots) {
      const int bz = slot / per_layer, by = (slot % per_layer) / block_dims_.x(), bx = slot % block_dims_.x();
      const int32_t b = allocate(bx, by, bz);
      if (block_seen_[std::size_t(b)] != frame_) {
        block_seen_[std::size_t(b)] = frame_;
        visible_.push_back(b);
      }
    }
}

// Per-frame constants of integration, plain data for the block kernel.
struct IntegrationFrame {
  const float* depth;  // row-major metres, `stride` floats per row
  int stride, cols, rows;
  float fx, fy, cx, cy;
  float R[9], t[3];  // camera_from_model, row-major
  float voxel_size, origin[3];
  float mu, inv_mu;
  int max_weight;
};

namespace {

// Eight lanes (a block row along x) in GCC's generic vectors: AVX2 in the x86-64-v3 clone,
// pairs of SSE registers in the baseline one.
typedef float Lanes __attribute__((vector_size(32)));
typedef int32_t IntLanes __attribute__((vector_size(32)));
typedef uint32_t WordLanes __attribute__((vector_size(32)));
static_assert(kBlockSide == 8, "one block row per vector");

inline bool anyLane(IntLanes m) {
  int32_t r = 0;
  for (int k = 0; k < 8; ++k) r |= m[k];
  return r != 0;
}

// One block's 8 x 8 x 8 voxels, a row of 8 along x at a time. Projective signed distance,
// measured along the viewing ray: (d - z) |K^-1 u|. Lanes whose pixel square leaves the
// image take depthAt's scalar path.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
__attribute__((target_clones("arch=x86-64-v3", "default")))
#endif
void integrateBlockKernel(const IntegrationFrame& f, const int base[3], TsdfVoxel* voxels, const cv::Mat& depth) {
  const float sx = f.R[0] * f.voxel_size, sy = f.R[3] * f.voxel_size, sz = f.R[6] * f.voxel_size;
  const Lanes lane = {0, 1, 2, 3, 4, 5, 6, 7}, zero = {}, one = zero + 1.f, half = zero + 0.5f;
  const IntLanes izero = {};
  for (int z = 0; z < kBlockSide; ++z)
    for (int y = 0; y < kBlockSide; ++y) {
      const float mx = f.origin[0] + (float(base[0]) + 0.5f) * f.voxel_size;
      const float my = f.origin[1] + (float(base[1] + y) + 0.5f) * f.voxel_size;
      const float mz = f.origin[2] + (float(base[2] + z) + 0.5f) * f.voxel_size;
      const Lanes px = f.R[0] * mx + f.R[1] * my + f.R[2] * mz + f.t[0] + lane * sx;
      const Lanes py = f.R[3] * mx + f.R[4] * my + f.R[5] * mz + f.t[1] + lane * sy;
      const Lanes pz = f.R[6] * mx + f.R[7] * my + f.R[8] * mz + f.t[2] + lane * sz;
      const IntLanes in_front = pz > zero + 1e-6f;
      const Lanes inv_z = one / (in_front ? pz : one);
      const Lanes xr = px * inv_z, yr = py * inv_z;
      const Lanes uf = f.fx * xr + f.cx, vf = f.fy * yr + f.cy;
      // Clamped before the conversion: a voxel far off the image must not overflow int.
      Lanes uc = uf < zero - 2.f ? zero - 2.f : uf, vc = vf < zero - 2.f ? zero - 2.f : vf;
      uc = uc > zero + float(f.cols) ? zero + float(f.cols) : uc;
      vc = vc > zero + float(f.rows) ? zero + float(f.rows) : vc;
      IntLanes u0 = __builtin_convertvector(uc, IntLanes), v0 = __builtin_convertvector(vc, IntLanes);
      u0 += uc < __builtin_convertvector(u0, Lanes);  // floor: the mask is -1 where truncation rounded up
      v0 += vc < __builtin_convertvector(v0, Lanes);
      const IntLanes inner = in_front & (u0 >= 0) & (v0 >= 0) & (u0 + 1 < f.cols) & (v0 + 1 < f.rows);
      // At the image border the nearest pixel may still hold depth: scalar below.
      const IntLanes border = in_front & ~inner & (uf > zero - 0.5f) & (vf > zero - 0.5f) &
                              (uf < zero + (f.cols - 0.5f)) & (vf < zero + (f.rows - 0.5f));
      if (!anyLane(inner | border)) continue;
      const IntLanes index = inner ? v0 * f.stride + u0 : izero;
      Lanes a, b, c, e;
      for (int k = 0; k < 8; ++k) {
        const float* q = f.depth + index[k];
        a[k] = q[0];
        b[k] = q[1];
        c[k] = q[f.stride];
        e[k] = q[f.stride + 1];
      }
      const Lanes au = uc - __builtin_convertvector(u0, Lanes), av = vc - __builtin_convertvector(v0, Lanes);
      const Lanes ab_lo = a < b ? a : b, ce_lo = c < e ? c : e, ab_hi = a > b ? a : b, ce_hi = c > e ? c : e;
      const Lanes lo = ab_lo < ce_lo ? ab_lo : ce_lo, hi = ab_hi > ce_hi ? ab_hi : ce_hi;
      const IntLanes smooth = (lo > zero) & (hi - lo < zero + f.mu);
      const Lanes bilinear = (a + au * (b - a)) * (one - av) + (c + au * (e - c)) * av;
      const IntLanes right = au >= half, lower = av >= half;
      const Lanes nearest = lower ? (right ? e : c) : (right ? b : a);
      Lanes d = inner ? (smooth ? bilinear : nearest) : zero;
      if (anyLane(border))
        for (int k = 0; k < 8; ++k)
          if (border[k]) d[k] = depthAt(depth, uf[k], vf[k], f.mu);
      if (!anyLane(d > zero)) continue;
      Lanes ray_len;
      for (int k = 0; k < 8; ++k) ray_len[k] = std::sqrt(1.f + xr[k] * xr[k] + yr[k] * yr[k]);
      const Lanes sdf = (d - pz) * ray_len;
      // No depth, or far behind the surface (occluded, unknown): the voxel stays.
      const IntLanes update = (d > zero) & (sdf >= zero - f.mu);
      if (!anyLane(update)) continue;
      Lanes tsdf = sdf * f.inv_mu;
      tsdf = tsdf > one ? one : tsdf;
      // A voxel as a little-endian word: weight << 16 | (uint16) sdf_q.
      TsdfVoxel* out = voxels + (z * kBlockSide + y) * kBlockSide;
      WordLanes words;
      std::memcpy(&words, out, sizeof(words));
      const IntLanes weight = IntLanes(words >> 16), sdf_q = IntLanes(words << 16) >> 16;
      const Lanes w = __builtin_convertvector(weight, Lanes);
      const Lanes fused = (__builtin_convertvector(sdf_q, Lanes) * w + tsdf * TsdfVoxel::kScale) / (w + one);
      const IntLanes q = __builtin_convertvector(fused + (fused >= zero ? half : -half), IntLanes);
      const IntLanes new_weight = weight + 1 < f.max_weight ? weight + 1 : izero + f.max_weight;
      words = update ? (WordLanes(new_weight) << 16) | (WordLanes(q) & 0xffffu) : words;
      std::memcpy(out, &words, sizeof(words));
    }
}

}  // namespace

void TsdfVolume::integrateBlock(int32_t b, const cv::Mat& depth, const IntegrationFrame& frame) {
  const Eigen::Vector3i base = block_coords_[std::size_t(b)] * kBlockSide;
  const int base_xyz[3] = {base.x(), base.y(), base.z()};
  integrateBlockKernel(frame, base_xyz, blocks_[std::size_t(b)].voxels, depth);
}

std::size_t TsdfVolume::integrate(const cv::Mat& depth, const PinholeCameraf& K, const Eigen::Isometry3f& T) {
  if (depth.type() != CV_32FC1) throw std::invalid_argument("TsdfVolume::integrate: expected CV_32FC1 depth in metres");
  if (depth.cols != K.width || depth.rows != K.height)
    throw std::invalid_argument("TsdfVolume::integrate: depth size differs from the intrinsics");
  allocateAlongRays(depth, K, T);
  IntegrationFrame frame;
  frame.depth = depth.ptr<float>(0);
  frame.stride = int(depth.step1());
  frame.cols = depth.cols;
  frame.rows = depth.rows;
  frame.fx = K.fx;
  frame.fy = K.fy;
  frame.cx = K.cx;
  frame.cy = K.cy;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) frame.R[3 * r + c] = T.linear()(r, c);
    frame.t[r] = T.translation()[r];
    frame.origin[r] = origin_[r];
  }
  frame.voxel_size = voxel_size_;
  frame.mu = truncation();
  frame.inv_mu = 1.f / frame.mu;
  frame.max_weight = int(params_.max_weight);
  const int n = int(visible_.size());
#pragma omp parallel for schedule(dynamic, 16)
  for (int i = 0; i < n; ++i) integrateBlock(visible_[std::size_t(i)], depth, frame);
  return visible_.size();
}

// Trilinear interpolation of the normalised distance at continuous voxel coordinates
// (voxel centres at integers); invalid when a corner is unobserved.
MARVIS_ALWAYS_INLINE float TsdfVolume::sampleNormalised(const Eigen::Vector3f& g, bool& valid) const {
  const int x0 = fastFloor(g.x()), y0 = fastFloor(g.y()), z0 = fastFloor(g.z());
  const float ax = g.x() - float(x0), ay = g.y() - float(y0), az = g.z() - float(z0);
  valid = false;
  if (x0 < 0 || y0 < 0 || z0 < 0 || x0 + 1 >= voxel_dims_.x() || y0 + 1 >= voxel_dims_.y() || z0 + 1 >= voxel_dims_.z())
    return 1.f;
  float c[8];
  const int lx = x0 % kBlockSide, ly = y0 % kBlockSide, lz = z0 % kBlockSide;
  if (lx < kBlockSide - 1 && ly < kBlockSide - 1 && lz < kBlockSide - 1) {
    // Common case: all eight corners in one block.
    const int32_t b = slot_to_block_[std::size_t(blockSlot(x0 / kBlockSide, y0 / kBlockSide, z0 / kBlockSide))];
    if (b < 0) return 1.f;
    const TsdfVoxel* v = &blocks_[std::size_t(b)].voxels[voxelInBlock(lx, ly, lz)];
    const int dy = kBlockSide, dz = kBlockSide * kBlockSide;
    const TsdfVoxel* corner[8] = {v, v + 1, v + dy, v + dy + 1, v + dz, v + dz + 1, v + dz + dy, v + dz + dy + 1};
    for (int k = 0; k < 8; ++k) {
      if (corner[k]->weight == 0) return 1.f;
      c[k] = float(corner[k]->sdf_q);
    }
  } else {
    // The corners straddle blocks (all inside the grid: checked above).
    for (int k = 0; k < 8; ++k) {
      const int x = x0 + (k & 1), y = y0 + ((k >> 1) & 1), z = z0 + (k >> 2);
      const int32_t b = slot_to_block_[std::size_t(blockSlot(x >> 3, y >> 3, z >> 3))];
      if (b < 0) return 1.f;
      const TsdfVoxel& v = blocks_[std::size_t(b)].voxels[voxelInBlock(x & 7, y & 7, z & 7)];
      if (v.weight == 0) return 1.f;
      c[k] = float(v.sdf_q);
    }
  }
  valid = true;
  const float c00 = c[0] + ax * (c[1] - c[0]), c10 = c[2] + ax * (c[3] - c[2]);
  const float c01 = c[4] + ax * (c[5] - c[4]), c11 = c[6] + ax * (c[7] - c[6]);
  const float c0 = c00 + ay * (c10 - c00), c1 = c01 + ay * (c11 - c01);
  return (c0 + az * (c1 - c0)) * (1.f / TsdfVoxel::kScale);
}

bool TsdfVolume::distanceAt(const Eigen::Vector3f& p, float& distance) const {
  bool valid;
  const float s = sampleNormalised((p - origin_) / voxel_size_ - Eigen::Vector3f::Constant(0.5f), valid);
  distance = s * truncation();
  return valid;
}

bool TsdfVolume::normalAt(const Eigen::Vector3f& p, Eigen::Vector3f& normal) const {
  return normalAtGrid((p - origin_) / voxel_size_ - Eigen::Vector3f::Constant(0.5f), normal);
}

MARVIS_ALWAYS_INLINE bool TsdfVolume::normalAtGrid(const Eigen::Vector3f& g, Eigen::Vector3f& normal) const {
  Eigen::Vector3f grad;
  for (int a = 0; a < 3; ++a) {
    Eigen::Vector3f d = Eigen::Vector3f::Zero();
    d[a] = 1.f;
    bool v1, v2;
    const float s1 = sampleNormalised(g + d, v1), s2 = sampleNormalised(g - d, v2);
    if (!v1 || !v2) return false;
    grad[a] = s1 - s2;
  }
  const float n = grad.norm();
  if (!(n > 1e-6f)) return false;
  normal = grad / n;
  return true;
}

ModelView TsdfVolume::rayCast(const PinholeCameraf& K, const Eigen::Isometry3f& T, float z_min, float z_max,
                              const cv::Rect& window, const cv::Mat& ray_range) const {
  ModelView view;
  rayCastInto(view, K, T, z_min, z_max, window, ray_range);
  return view;
}

namespace {
// Inclusive pixel bounds, within the image, of eight points (a box's corners) in the camera
// frame; the whole image when one lies behind the camera. No ray outside them meets the box.
struct PixelBounds {
  int u_lo, u_hi, v_lo, v_hi;
};
PixelBounds projectedBounds(const Eigen::Vector3f (&corners_camera)[8], const PinholeCameraf& K) {
  PixelBounds b{K.width, -1, K.height, -1};
  for (const Eigen::Vector3f& pc : corners_camera) {
    if (pc.z() <= 1e-3f) return {0, K.width - 1, 0, K.height - 1};
    const float u = K.fx * pc.x() / pc.z() + K.cx, v = K.fy * pc.y() / pc.z() + K.cy;
    b.u_lo = std::min(b.u_lo, int(std::floor(u)));
    b.u_hi = std::max(b.u_hi, int(std::ceil(u)));
    b.v_lo = std::min(b.v_lo, int(std::floor(v)));
    b.v_hi = std::max(b.v_hi, int(std::ceil(v)));
  }
  b.u_lo = std::max(b.u_lo, 0);
  b.v_lo = std::max(b.v_lo, 0);
  b.u_hi = std::min(b.u_hi, K.width - 1);
  b.v_hi = std::min(b.v_hi, K.height - 1);
  return b;
}

// Whether m kept its memory.
bool reuseOrCreate(cv::Mat& m, int rows, int cols, int type) {
  if (m.u && m.u->refcount > 1) m.release();  // shared: leave the other holder its copy
  const uchar* before = m.data;
  m.create(rows, cols, type);
  return before && m.data == before;
}
}  // namespace

namespace {
void clearViewRow(ModelView& view, int v, int x, int width) {
  std::fill_n(view.vertices.ptr<float>(v) + 3 * x, 3 * width, std::numeric_limits<float>::quiet_NaN());
  std::fill_n(view.normals.ptr<float>(v) + 3 * x, 3 * width, std::numeric_limits<float>::quiet_NaN());
  std::fill_n(view.depth.ptr<float>(v) + x, width, 0.f);
}
}  // namespace

void clearViewMaps(ModelView& view, const cv::Rect& area) {
#pragma omp parallel for schedule(static)
  for (int v = area.y; v < area.br().y; ++v) clearViewRow(view, v, area.x, area.width);
}

bool reuseViewMaps(ModelView& view, int rows, int cols) {
  const bool vertices = reuseOrCreate(view.vertices, rows, cols, CV_32FC3);
  const bool normals = reuseOrCreate(view.normals, rows, cols, CV_32FC3);
  const bool depth = reuseOrCreate(view.depth, rows, cols, CV_32FC1);
  return vertices && normals && depth;
}

void TsdfVolume::rayCastInto(ModelView& view, const PinholeCameraf& K, const Eigen::Isometry3f& T, float z_min,
                             float z_max, const cv::Rect& window, const cv::Mat& ray_range) const {
  const cv::Rect image(0, 0, K.width, K.height);
  const cv::Rect range_area = window.empty() ? image : window;
  if (!ray_range.empty() && (ray_range.type() != CV_32FC2 || ray_range.size() != range_area.size()))
    throw std::invalid_argument("TsdfVolume::rayCast: ray_range must be CV_32FC2 of the window's size");
  if (!window.empty() && (window & image) != window)
    throw std::invalid_argument("TsdfVolume::rayCast: the window leaves the image");
  // Into the view's own memory when it has the size, clearing only what the last producer
  // wrote and what this cast may write (640x480 maps are 8.6 MB: clearing them whole cost as
  // much as casting a head's window).
  const bool reused = reuseViewMaps(view, K.height, K.width);
  const cv::Rect stale = reused && !view.written.empty() ? (view.written & image) : image;
  if (blocks_.empty()) {
    clearViewMaps(view, stale);
    view.written = cv::Rect();  // not known: the next producer clears the whole image
    return;
  }

  // Rays only need to cross the box of allocated blocks (model frame, grid units).
  const Eigen::Vector3f box_lo = used_min_.cast<float>() * kBlockSide - Eigen::Vector3f::Constant(0.5f);
  const Eigen::Vector3f box_hi =
      (used_max_ + Eigen::Vector3i::Ones()).cast<float>() * kBlockSide - Eigen::Vector3f::Constant(0.5f);
  const Eigen::Isometry3f model_from_camera = T.inverse();
  const Eigen::Matrix3f R_cm = T.linear();
  // Camera centre and per-pixel ray directions in grid units (voxel centres at integers).
  const Eigen::Vector3f origin_g =
      (model_from_camera.translation() - origin_) / voxel_size_ - Eigen::Vector3f::Constant(0.5f);
  const Eigen::Matrix3f R_mc = model_from_camera.linear();

  // The image rectangle that the box of allocated blocks projects to.
  Eigen::Vector3f corners[8];
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3f corner_g((k & 1) ? box_hi.x() : box_lo.x(), (k & 2) ? box_hi.y() : box_lo.y(),
                                   (k & 4) ? box_hi.z() : box_lo.z());
    corners[k] = T * (origin_ + (corner_g + Eigen::Vector3f::Constant(0.5f)) * voxel_size_);
  }
  const PixelBounds bounds = projectedBounds(corners, K);
  int u_lo = bounds.u_lo, u_hi = bounds.u_hi, v_lo = bounds.v_lo, v_hi = bounds.v_hi;
  if (!window.empty()) {
    u_lo = std::max(u_lo, window.x);
    v_lo = std::max(v_lo, window.y);
    u_hi = std::min(u_hi, window.br().x - 1);
    v_hi = std::min(v_hi, window.br().y - 1);
  }

  const cv::Rect cast = u_lo <= u_hi && v_lo <= v_hi ? cv::Rect(u_lo, v_lo, u_hi - u_lo + 1, v_hi - v_lo + 1) : cv::Rect();
  const cv::Rect to_clear = cast.empty() ? stale : stale.empty() ? cast : (stale | cast);
  const RayCastFrame frame{K,     T,     model_from_camera, R_cm,           R_mc, origin_g, box_lo, box_hi,
                           z_min, z_max, ray_range,         range_area.tl()};
  // Cast in square tiles: neighbouring rays sample the same voxels, and a tile's blocks stay
  // in the core's first-level cache where a whole row's do not.
  constexpr int kTile = 8;
  const int tiles_x = (u_hi - u_lo + kTile) / kTile, tiles_y = std::max(0, (v_hi - v_lo + kTile) / kTile);
#pragma omp parallel
  {
#pragma omp for schedule(static)
    for (int v = to_clear.y; v < to_clear.br().y; ++v) clearViewRow(view, v, to_clear.x, to_clear.width);
#pragma omp for schedule(dynamic, 2)
    for (int tile = 0; tile < tiles_x * tiles_y; ++tile) {
      const int u0 = u_lo + (tile % tiles_x) * kTile, v0 = v_lo + (tile / tiles_x) * kTile;
      for (int v = v0; v <= std::min(v0 + kTile - 1, v_hi); ++v)
        castSpan(frame, v, u0, std::min(u0 + kTile - 1, u_hi), view);
    }
  }
  view.written = cast;  // nothing beyond it: cleared now or before
}

// Pixels u_lo..u_hi of image row v, for rayCast. Compiled for baseline x86-64 and for
// x86-64-v3 (AVX2, FMA) with every call inlined; the loader picks what the CPU runs (ifunc).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
__attribute__((target_clones("arch=x86-64-v3", "default"), flatten))
#endif
void TsdfVolume::castSpan(const RayCastFrame& fr, int v, int u_lo, int u_hi, ModelView& view) const {
  const PinholeCameraf& K = fr.K;
  const Eigen::Matrix3f& R_cm = fr.R_cm;
  const Eigen::Matrix3f& R_mc = fr.R_mc;
  const Eigen::Vector3f& origin_g = fr.origin_g;
  const Eigen::Vector3f& box_lo = fr.box_lo;
  const Eigen::Vector3f& box_hi = fr.box_hi;
  const float z_min = fr.z_min, z_max = fr.z_max;
  const cv::Mat& ray_range = fr.ray_range;
  const float mu_vox = params_.truncation_voxels;
  cv::Vec3f* vert_row = view.vertices.ptr<cv::Vec3f>(v);
  cv::Vec3f* norm_row = view.normals.ptr<cv::Vec3f>(v);
  float* depth_row = view.depth.ptr<float>(v);
  const cv::Vec2f* range_row = ray_range.empty() ? nullptr : ray_range.ptr<cv::Vec2f>(v - fr.range_origin.y);
  const int range_x = fr.range_origin.x;  // range_row[u - range_x] is pixel (u, v)'s
  for (int u = u_lo; u <= u_hi; ++u) {
    if (range_row && !(range_row[u - range_x][0] > 0)) continue;
    const Eigen::Vector3f ray_c((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.f);  // z = 1: t is depth
    const Eigen::Vector3f dir = R_mc * ray_c / voxel_size_;                  // grid units per metre of z
    // Slab intersection with the allocated box.
    float t0 = z_min, t1 = z_max;
    if (range_row) {
      t0 = std::max(t0, range_row[u - range_x][0]);
      t1 = std::min(t1, range_row[u - range_x][1]);
    }
    for (int a = 0; a < 3; ++a) {
      if (std::abs(dir[a]) < 1e-12f) {
        if (origin_g[a] < box_lo[a] || origin_g[a] > box_hi[a]) t1 = -1;
        continue;
      }
      float ta = (box_lo[a] - origin_g[a]) / dir[a], tb = (box_hi[a] - origin_g[a]) / dir[a];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (t0 >= t1) continue;
    const float dir_len = dir.norm();                 // voxels per unit t
    const float min_step = 0.5f / dir_len;            // half a voxel
    const float free_step = 0.8f * mu_vox / dir_len;  // t per unit of s: 0.8 of the distance it promises
    const float block_skip = float(kBlockSide) / dir_len;
    float t = t0, prev_t = t0, prev_s = 1.f;
    bool prev_valid = false;
    while (t < t1) {
      const Eigen::Vector3f g = origin_g + dir * t;
      {
        // Not allocated (or outside the grid): skip half a block without sampling.
        const int bx = fastFloor(g.x() + 0.5f) >> 3, by = fastFloor(g.y() + 0.5f) >> 3,
                  bz = fastFloor(g.z() + 0.5f) >> 3;
        if (bx < 0 || by < 0 || bz < 0 || bx >= block_dims_.x() || by >= block_dims_.y() || bz >= block_dims_.z() ||
            slot_to_block_[std::size_t(blockSlot(bx, by, bz))] < 0) {
          prev_valid = false;
          t += 0.5f * block_skip;
          continue;
        }
      }
      bool valid;
      const float s = sampleNormalised(g, valid);
      if (!valid) {  // in an allocated block, but a corner is unobserved: step a voxel
        prev_valid = false;
        t += 2.f * min_step;
        continue;
      }
      if (prev_valid && prev_s > 0 && s <= 0) {
        // Zero crossing between the last two samples: linear interpolation.
        const float t_hit = prev_t + (t - prev_t) * prev_s / (prev_s - s);
        const Eigen::Vector3f pc = ray_c * t_hit;
        Eigen::Vector3f n;
        if (normalAtGrid(origin_g + dir * t_hit, n)) {
          const Eigen::Vector3f nc = R_cm * n;
          vert_row[u] = cv::Vec3f(pc.x(), pc.y(), pc.z());
          norm_row[u] = cv::Vec3f(nc.x(), nc.y(), nc.z());
          depth_row[u] = pc.z();
        }
        break;
      }
      if (prev_valid && prev_s < 0 && s > 0) break;  // left a surface from behind: no front face here
      prev_valid = true;
      prev_s = s;
      prev_t = t;
      // Step by the distance the field promises is free (in voxels), at least half a voxel.
      t += std::max(min_step, s * free_step);
    }
  }
}

// ---- Algorithm 4: the clipped region of the model ------------------------------------------

bool ClippedRegion::empty() const {
  if (!(volume.half.minCoeff() > 0)) return true;
  for (int k = 0; k < 8; ++k) {  // the kept box is convex: it holds the volume's box if it holds its corners
    const Eigen::Vector3f corner((k & 1) ? 1.f : -1.f, (k & 2) ? 1.f : -1.f, (k & 4) ? 1.f : -1.f);
    if (!kept.contains(volume.centre + volume.axes * corner.cwiseProduct(volume.half * 0.999f))) return false;
  }
  return true;
}

namespace {
// Where the line o + d t lies inside the box (given in the same units), narrowing [t0, t1].
void clipToBox(const Eigen::Vector3f& o, const Eigen::Vector3f& d, const Eigen::Vector3f& centre,
               const Eigen::Matrix3f& axes, const Eigen::Vector3f& half, float& t0, float& t1) {
  const Eigen::Vector3f q = axes.transpose() * (o - centre), qd = axes.transpose() * d;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(qd[a]) < 1e-12f) {
      if (std::abs(q[a]) > half[a]) t1 = -1;
      continue;
    }
    float ta = (-half[a] - q[a]) / qd[a], tb = (half[a] - q[a]) / qd[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
}
}  // namespace

cv::Mat TsdfVolume::castClippedRegion(const PinholeCameraf& K, const Eigen::Isometry3f& T, const ClippedRegion& region,
                                      const ClippedCastParams& p, const cv::Mat& model_depth) const {
  if (K.width <= 0 || K.height <= 0 || !(K.fx > 0) || !(K.fy > 0))
    throw std::invalid_argument("TsdfVolume::castClippedRegion: the camera has no size or focal length");
  if (!(p.step_voxels > 0) || !(p.near_step_factor > 0) || p.near_step_factor > 1 || !(p.near_surface >= 0))
    throw std::invalid_argument("TsdfVolume::castClippedRegion: step > 0, 0 < w_s <= 1 and t_prox >= 0 are needed");
  if (!model_depth.empty() &&
      (model_depth.type() != CV_32FC1 || model_depth.cols != K.width || model_depth.rows != K.height))
    throw std::invalid_argument("TsdfVolume::castClippedRegion: the model depth must be CV_32FC1 of the camera's size");
  cv::Mat mask(K.height, K.width, CV_8UC1, cv::Scalar(0));
  if (blocks_.empty() || region.empty()) return mask;

  // Grid units (voxel centres at integers), as rayCast.
  const Eigen::Isometry3f model_from_camera = T.inverse();
  const Eigen::Matrix3f R_mc = model_from_camera.linear();
  const Eigen::Vector3f half_voxel = Eigen::Vector3f::Constant(0.5f);
  const Eigen::Vector3f origin_g = (model_from_camera.translation() - origin_) / voxel_size_ - half_voxel;
  const Eigen::Vector3f box_lo = used_min_.cast<float>() * kBlockSide - half_voxel;
  const Eigen::Vector3f box_hi = (used_max_ + Eigen::Vector3i::Ones()).cast<float>() * kBlockSide - half_voxel;
  const Eigen::Vector3f volume_centre_g = (region.volume.centre - origin_) / voxel_size_ - half_voxel;
  const Eigen::Vector3f volume_half_g = region.volume.half / voxel_size_;

  // Only rays through the volume's box can meet the clipped region.
  Eigen::Vector3f corners[8];
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3f corner((k & 1) ? 1.f : -1.f, (k & 2) ? 1.f : -1.f, (k & 4) ? 1.f : -1.f);
    corners[k] = T * (region.volume.centre + region.volume.axes * corner.cwiseProduct(region.volume.half));
  }
  const PixelBounds bounds = projectedBounds(corners, K);
  const int u_lo = bounds.u_lo, u_hi = bounds.u_hi, v_lo = bounds.v_lo, v_hi = bounds.v_hi;

#pragma omp parallel for schedule(dynamic, 4)
  for (int v = v_lo; v <= v_hi; ++v) {
    uchar* row = mask.ptr<uchar>(v);
    const float* depth_row = model_depth.empty() ? nullptr : model_depth.ptr<float>(v);
    for (int u = u_lo; u <= u_hi; ++u) {
      const Eigen::Vector3f ray_c((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.f);  // z = 1: t is depth
      const Eigen::Vector3f dir = R_mc * ray_c / voxel_size_;
      float t0 = 1e-3f, t1 = std::numeric_limits<float>::max();
      if (depth_row) {
        if (!(depth_row[u] > 0)) continue;
        t0 = depth_row[u] - truncation();
        t1 = depth_row[u] + 0.5f * truncation();
      }
      clipToBox(origin_g, dir, 0.5f * (box_lo + box_hi), Eigen::Matrix3f::Identity(), 0.5f * (box_hi - box_lo), t0, t1);
      clipToBox(origin_g, dir, volume_centre_g, region.volume.axes, volume_half_g, t0, t1);
      if (t0 >= t1) continue;
      // A segment within the kept box (convex: both ends in it) cannot cross in the clipped region.
      auto model_at = [&](float t) {
        return Eigen::Vector3f(origin_ + (origin_g + dir * t + half_voxel) * voxel_size_);
      };
      if (region.kept.contains(model_at(t0)) && region.kept.contains(model_at(t1))) continue;
      float t_hit;
      if (!firstCrossing(origin_g, dir, t0, t1, p, t_hit)) continue;
      if (region.contains(model_at(t_hit))) row[u] = 255;
    }
  }
  return mask;
}

// The first crossing from outside to inside along origin_g + dir t, t in [t0, t1]: Algorithm
// 4's march (the step w_s near the surface, |distance| < t_prox), skipping unallocated blocks.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
__attribute__((target_clones("arch=x86-64-v3", "default"), flatten))
#endif
bool TsdfVolume::firstCrossing(const Eigen::Vector3f& origin_g, const Eigen::Vector3f& dir, float t0, float t1,
                               const ClippedCastParams& p, float& t_hit) const {
  const float per_voxel = 1.f / dir.norm();  // t per voxel
  const float fine = p.step_voxels * p.near_step_factor * per_voxel;
  const float coarse = p.adaptive ? p.step_voxels * per_voxel : fine;
  const float block_skip = 0.5f * kBlockSide * per_voxel;
  float t = t0, prev_t = t0, prev_s = 1.f;
  bool prev_valid = false;
  while (t < t1) {
    const Eigen::Vector3f g = origin_g + dir * t;
    const int bx = fastFloor(g.x() + 0.5f) >> 3, by = fastFloor(g.y() + 0.5f) >> 3, bz = fastFloor(g.z() + 0.5f) >> 3;
    if (bx < 0 || by < 0 || bz < 0 || bx >= block_dims_.x() || by >= block_dims_.y() || bz >= block_dims_.z() ||
        slot_to_block_[std::size_t(blockSlot(bx, by, bz))] < 0) {
      prev_valid = false;
      t += block_skip;
      continue;
    }
    bool valid;
    const float s = sampleNormalised(g, valid);
    if (!valid) {
      prev_valid = false;
      t += per_voxel;
      continue;
    }
    if (prev_valid && prev_s > 0 && s <= 0) {
      t_hit = prev_t + (t - prev_t) * prev_s / (prev_s - s);
      return true;
    }
    if (prev_valid && prev_s < 0 && s > 0) return false;  // left a surface from behind: no front face
    prev_valid = true;
    prev_s = s;
    prev_t = t;
    t += std::abs(s) < p.near_surface ? fine : coarse;
  }
  return false;
}

void TsdfVolume::forEachBlock(const std::function<void(const Eigen::Vector3i&, const TsdfBlock&)>& f) const {
  for (std::size_t i = 0; i < blocks_.size(); ++i) f(block_coords_[i], blocks_[i]);
}

void TsdfVolume::save(const std::string& path) const {
  marvis_msgs::writeFileAtomically(path, "TSDF file", [&](std::ostream& out) {
    out.write(kMagic, sizeof(kMagic));
    out.write(reinterpret_cast<const char*>(params_.size_m.data()), 3 * sizeof(float));
    out.write(reinterpret_cast<const char*>(&params_.resolution), sizeof(int));
    out.write(reinterpret_cast<const char*>(&params_.truncation_voxels), sizeof(float));
    out.write(reinterpret_cast<const char*>(&params_.max_weight), sizeof(float));
    const uint64_t n = blocks_.size();
    out.write(reinterpret_cast<const char*>(&n), sizeof(n));
    for (std::size_t i = 0; i < blocks_.size(); ++i) {
      out.write(reinterpret_cast<const char*>(block_coords_[i].data()), 3 * sizeof(int));
      out.write(reinterpret_cast<const char*>(&blocks_[i]), sizeof(TsdfBlock));
    }
  });
}

TsdfVolume TsdfVolume::load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open TSDF file " + path);
  char magic[sizeof(kMagic)];
  in.read(magic, sizeof(magic));
  const bool float_voxels = in && std::memcmp(magic, kMagicFloat, sizeof(kMagic)) == 0;
  if (!in || (!float_voxels && std::memcmp(magic, kMagic, sizeof(kMagic)) != 0))
    throw std::runtime_error(path + " is not a MARVIS TSDF file");
  TsdfParams p;
  in.read(reinterpret_cast<char*>(p.size_m.data()), 3 * sizeof(float));
  in.read(reinterpret_cast<char*>(&p.resolution), sizeof(int));
  in.read(reinterpret_cast<char*>(&p.truncation_voxels), sizeof(float));
  in.read(reinterpret_cast<char*>(&p.max_weight), sizeof(float));
  uint64_t n = 0;
  in.read(reinterpret_cast<char*>(&n), sizeof(n));
  if (!in || p.resolution < kBlockSide || p.resolution > 4096 || !(p.size_m.minCoeff() > 0) ||
      p.size_m.maxCoeff() > 10 || !(p.truncation_voxels >= 1 && p.truncation_voxels < 1000) ||
      !(p.max_weight >= 1 && p.max_weight <= 65535))
    throw std::runtime_error(path + ": corrupt TSDF header");
  std::optional<TsdfVolume> grid;
  try {
    grid.emplace(p);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path + ": corrupt TSDF header (" + e.what() + ")");
  }
  TsdfVolume& volume = *grid;
  if (n > std::size_t(volume.block_dims_.prod())) throw std::runtime_error(path + ": corrupt TSDF block count");
  for (uint64_t i = 0; i < n; ++i) {
    Eigen::Vector3i c;
    in.read(reinterpret_cast<char*>(c.data()), 3 * sizeof(int));
    if (!in || (c.array() < 0).any() || (c.array() >= volume.block_dims_.array()).any())
      throw std::runtime_error(path + ": truncated or corrupt TSDF block");
    const int32_t b = volume.allocate(c.x(), c.y(), c.z());
    TsdfBlock& block = volume.blocks_[std::size_t(b)];
    if (float_voxels) {  // the first format: (distance / mu, weight) as two floats
      float pairs[2 * kBlockVoxels];
      in.read(reinterpret_cast<char*>(pairs), sizeof(pairs));
      for (int k = 0; k < kBlockVoxels; ++k) {
        const float d = pairs[2 * k], w = pairs[2 * k + 1];
        if (!std::isfinite(d) || !(w >= 1)) continue;  // unobserved (or corrupt): left so
        block.voxels[k].sdf_q = TsdfVoxel::quantize(std::clamp(d, -1.f, 1.f));
        block.voxels[k].weight = uint16_t(std::min(w, p.max_weight));
      }
    } else {
      in.read(reinterpret_cast<char*>(&block), sizeof(TsdfBlock));
    }
    if (!in) throw std::runtime_error(path + ": truncated TSDF block data");
  }
  return std::move(volume);
}

}  // namespace marvis_tracking
