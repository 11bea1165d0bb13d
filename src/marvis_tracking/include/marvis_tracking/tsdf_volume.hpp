// The reference model of KinectFusion (the dissertation's chapter 3): a truncated signed distance field
// over a 70 x 70 x 140 cm box at 512 voxels across (1.37 mm voxels), stored sparsely in
// 8^3-voxel blocks that are allocated only where a depth measurement falls (a head fills a
// few thousand of the 64 x 64 x 128 block slots). Blocks are found through a dense index
// grid rather than a hash: at this size the grid costs 2 MB and a lookup is one load.
//
// Frames: the model frame is `patient_head`; the box is centred on its origin, its long side
// along the model's z axis (superior). Poses are camera_from_model (camera optical frame).
// Signed distances are positive outside the surface (in front of it, seen from the camera)
// and stored normalised by the truncation distance, in [-1, 1].
#pragma once

#include "marvis_tracking/depth_preprocessing.hpp"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace marvis_tracking {

struct TsdfParams {
  Eigen::Vector3f size_m{0.70f, 0.70f, 1.40f};  // box edge lengths along model x, y, z
  int resolution = 512;                         // voxels along the shortest edge (256 for the fast option)
  float truncation_voxels = 8.f;                // truncation distance mu in voxels (8 x 1.37 mm = 10.9 mm)
  float max_weight = 128.f;                     // running-average weight cap: old views fade slowly (<= 65535)
  int allocation_stride = 2;                    // every n-th depth pixel allocates blocks (blocks are ~8 px wide)
};

// 4 bytes, as KinectFusion stores it: a fixed-point distance and an integer weight, half of
// two floats' footprint (a head's model: 10.6 MB instead of 19). Integration reads and
// writes a block row of 8 voxels as one 32-byte vector.
struct TsdfVoxel {
  static constexpr float kScale = 32767.f;  // distance / mu = sdf_q / kScale
  int16_t sdf_q = 32767;                    // signed distance / mu, clamped to [-1, 1], fixed point
  uint16_t weight = 0;                      // observations fused, capped at TsdfParams::max_weight; 0: never observed
  float sdf() const { return float(sdf_q) * (1.f / kScale); }
  static int16_t quantize(float sdf) {  // sdf in [-1, 1], rounded to the nearest step
    const float q = sdf * kScale;
    return int16_t(q >= 0 ? q + 0.5f : q - 0.5f);
  }
};

constexpr int kBlockSide = 8;
constexpr int kBlockVoxels = kBlockSide * kBlockSide * kBlockSide;
// Most block slots a volume's dense index may have (64 MB of index; a head's box has 0.5 M).
constexpr std::size_t kMaxBlockSlots = std::size_t(1) << 24;

struct TsdfBlock {
  TsdfVoxel voxels[kBlockVoxels];  // x fastest, then y, then z
};

struct IntegrationFrame;  // tsdf_volume.cpp

// The model seen from a camera: CV_32FC3 vertices and outward normals in the camera frame
// (NaN where the ray misses) and CV_32FC1 depth z in metres (0 where it misses).
struct ModelView {
  cv::Mat vertices, normals, depth;
  // Every pixel outside it is empty, so that a producer reusing the maps need clear only it;
  // an empty rectangle: not known.
  cv::Rect written;
};

// Gives the view's maps rows x cols, in their own memory when it fits and no other cv::Mat
// shares it (a holder of a copy keeps its pixels); true when all three kept their memory, so
// that what `written` says of their contents still holds.
bool reuseViewMaps(ModelView& view, int rows, int cols);
// Empties the view's maps within area (NaN vertices and normals, depth 0), rows in parallel.
void clearViewMaps(ModelView& view, const cv::Rect& area);

// A box with its own axes: centre, unit axes (columns) and half edge lengths, metres.
struct OrientedBox {
  Eigen::Vector3f centre = Eigen::Vector3f::Zero(), half = Eigen::Vector3f::Zero();
  Eigen::Matrix3f axes = Eigen::Matrix3f::Identity();
  bool contains(const Eigen::Vector3f& p) const {
    return ((axes.transpose() * (p - centre)).cwiseAbs() - half).maxCoeff() <= 0.f;
  }
};

// What the renderer clips away of the medical volume, in the model frame: inside the volume's
// box, outside the box it keeps. Empty when the kept box holds the whole volume.
struct ClippedRegion {
  OrientedBox volume, kept;
  bool contains(const Eigen::Vector3f& p) const { return volume.contains(p) && !kept.contains(p); }
  bool empty() const;
};

// Algorithm 4 of the dissertation (VB-MRI's clipped model): the ray's step, and the finer one near the surface that
// puts the zero crossing precisely where the surface meets a clipping plane.
struct ClippedCastParams {
  float step_voxels = 4.f;         // away from the surface (half the truncation distance)
  float near_surface = 0.5f;       // t_prox: |normalised distance| below which the step is finer
  float near_step_factor = 0.25f;  // w_s: the finer step, as a fraction of step_voxels
  bool adaptive = true;            // false: the fine step everywhere (the seed's uniform comparison)
};

class TsdfVolume {
 public:
  explicit TsdfVolume(const TsdfParams& params = {});

  const TsdfParams& params() const { return params_; }
  float voxelSize() const { return voxel_size_; }
  float truncation() const { return voxel_size_ * params_.truncation_voxels; }
  const Eigen::Vector3i& voxelDims() const { return voxel_dims_; }
  const Eigen::Vector3i& blockDims() const { return block_dims_; }
  std::size_t allocatedBlocks() const { return blocks_.size(); }
  std::size_t memoryBytes() const;

  // Fuses one depth map (CV_32FC1 metres, 0 = none) seen at camera_from_model.
  // Returns the number of blocks updated.
  std::size_t integrate(const cv::Mat& depth_m, const PinholeCameraf& K, const Eigen::Isometry3f& camera_from_model);

  // Ray casts the zero crossing (first crossing from outside to inside, interpolated)
  // into a view with intrinsics K, for depths in [z_min, z_max].
  // Only pixels inside `window` are cast when it is not empty (the tracker casts around the
  // live head: nothing else can pair with it). `ray_range` (CV_32FC2 of the window's size, or
  // the image's without a window; optional) gives each pixel the depths to march between
  // (near, far), near 0 to skip the pixel: what the last frame saw.
  ModelView rayCast(const PinholeCameraf& K, const Eigen::Isometry3f& camera_from_model, float z_min = 0.2f,
                    float z_max = 3.0f, const cv::Rect& window = cv::Rect(),
                    const cv::Mat& ray_range = cv::Mat()) const;
  // The same into `view`, reusing its images where nobody else holds them (a frame's
  // 8.6 MB, allocated afresh, costs page faults).
  void rayCastInto(ModelView& view, const PinholeCameraf& K, const Eigen::Isometry3f& camera_from_model, float z_min,
                   float z_max, const cv::Rect& window, const cv::Mat& ray_range) const;

  // Algorithm 4: CV_8UC1 (K's size), 255 where the ray's first zero crossing (outside to
  // inside) lies in `region`, else 0. Rays are marched only through the volume's box, and,
  // given `model_depth` (CV_32FC1 of K's size: this pose's rayCast depth), only where it has a
  // surface and from a truncation distance before it to half of one behind it: the tracker
  // has just cast this pose, and whole rays through the volume's box cost several times as much.
  cv::Mat castClippedRegion(const PinholeCameraf& K, const Eigen::Isometry3f& camera_from_model,
                            const ClippedRegion& region, const ClippedCastParams& params = {},
                            const cv::Mat& model_depth = cv::Mat()) const;

  // Trilinear signed distance in metres at a model point; false where any of the eight
  // voxels is unobserved.
  bool distanceAt(const Eigen::Vector3f& p_model, float& distance_m) const;
  // Normalised gradient of the distance (outward normal) by central differences.
  bool normalAt(const Eigen::Vector3f& p_model, Eigen::Vector3f& normal) const;

  // Voxel centre of integer voxel index (model frame, metres).
  Eigen::Vector3f voxelCentre(const Eigen::Vector3i& index) const {
    return origin_ + (index.cast<float>() + Eigen::Vector3f::Constant(0.5f)) * voxel_size_;
  }
  const TsdfVoxel* voxel(const Eigen::Vector3i& index) const;

  // Calls f(block_index, block) for every allocated block (block_index in block units).
  void forEachBlock(const std::function<void(const Eigen::Vector3i&, const TsdfBlock&)>& f) const;

  void clear();
  // Binary file: parameters, then each allocated block. Throws std::runtime_error.
  void save(const std::string& path) const;
  static TsdfVolume load(const std::string& path);

 private:
  int blockSlot(int bx, int by, int bz) const { return (bz * block_dims_.y() + by) * block_dims_.x() + bx; }
  int32_t allocate(int bx, int by, int bz);
  void allocateAlongRays(const cv::Mat& depth_m, const PinholeCameraf& K, const Eigen::Isometry3f& camera_from_model);
  void integrateBlock(int32_t block, const cv::Mat& depth_m, const IntegrationFrame& frame);
  float sampleNormalised(const Eigen::Vector3f& grid, bool& valid) const;  // grid = voxel coords
  bool normalAtGrid(const Eigen::Vector3f& grid, Eigen::Vector3f& normal) const;
  struct RayCastFrame {  // per-frame constants of rayCast
    const PinholeCameraf& K;
    Eigen::Isometry3f camera_from_model, model_from_camera;
    Eigen::Matrix3f R_cm, R_mc;
    Eigen::Vector3f origin_g, box_lo, box_hi;  // camera centre and allocated box, grid units
    float z_min, z_max;
    const cv::Mat& ray_range;
    cv::Point range_origin;  // image position of ray_range's first pixel
  };
  void castSpan(const RayCastFrame& frame, int v, int u_lo, int u_hi, ModelView& view) const;
  bool firstCrossing(const Eigen::Vector3f& origin_g, const Eigen::Vector3f& dir, float t0, float t1,
                     const ClippedCastParams& params, float& t_hit) const;

  TsdfParams params_;
  float voxel_size_;
  Eigen::Vector3i voxel_dims_, block_dims_;
  Eigen::Vector3f origin_;              // model position of the box's corner
  std::vector<int32_t> slot_to_block_;  // -1: not allocated
  std::vector<TsdfBlock> blocks_;
  std::vector<Eigen::Vector3i> block_coords_;
  std::vector<uint32_t> block_seen_;  // frame stamp of the last integration that touched it
  std::vector<int32_t> visible_;      // blocks touched by the current frame
  uint32_t frame_ = 0;
  Eigen::Vector3i used_min_, used_max_;  // bounds of allocated blocks (block units)
};

}  // namespace marvis_tracking
