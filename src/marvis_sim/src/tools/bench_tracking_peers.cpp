// bench_tracking_peers: the peer systems the tracking benchmark is compared against, run on
// the same recordings, voxel size and truncation as marvis_tracking's KinectFusion.
//  - Open3D 0.16 (Debian), tensor VoxelBlockGrid on CPU:0: integration of the depth at the
//    ground-truth poses and ray casting of depth, vertices and normals, per frame, over the
//    first --o3d-frames frames of each `scan` recording (after --warmup frames); both block
//    resolutions 8 and 16 (Open3D alone). The summary's comparison with ours runs both in this
//    process, interleaved frame by frame, over the same image region (runInterleaved).
//  - OpenCV 4.6 contrib cv::rgbd::FastICPOdometry (KinFu's frame-to-frame ICP) on each `live`
//    recording, depth cut at 1.3 m and restricted to the head (HeadFrames), each frame's
//    pyramids built once: with OpenCV's default parameters and with ours, one after the other
//    on the same frames. Time per frame and the chained trajectory from the true first pose
//    against the ground truth, failed frames counted and left out of the errors. Also, as the
//    issue measured it before, FastICPOdometry on the first --icp-scan-frames frames of each scan.
//  - Open3D's tensor slam::Model, the frame-to-model peer (see runOpen3dSlam).
// Usage: bench_tracking_peers [--data DIR] [--out JSON] [--o3d-frames N] [--icp-frames N]
//                             [--icp-scan-frames N] [--slam-frames N] [--no-slam] [--no-interleaved] BAG...
// Each bag's sidecar (<bag>.yaml) names its head and script; a head's scan comes before its live.
#include "marvis_render/volume_io.hpp"
#include "marvis_sim/bag_frames.hpp"
#include "marvis_sim/recording.hpp"
#include "marvis_sim/trajectory_metrics.hpp"
#include "marvis_tracking/face_segmentation.hpp"
#include "marvis_tracking/kinfu_tracker.hpp"
#include "marvis_tracking/tsdf_volume.hpp"

#include "fast_icp_peer.hpp"

#include <omp.h>
#include <open3d/core/Tensor.h>
#include <open3d/t/geometry/Image.h>
#include <open3d/t/geometry/VoxelBlockGrid.h>
#include <open3d/t/pipelines/slam/Model.h>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/rgbd.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <vector>

using namespace marvis_sim;

namespace {

// The sensor's fixed depth error (--depth-pattern), taken off every raw depth image as for
// ours (bench_tracking --depth-pattern): the peers get the same frames. Empty: none.
marvis_tracking::DepthPattern g_depth_pattern;

// The reference model's settings, taken from marvis_tracking::TsdfParams so that the peers
// follow ours (0.7 m over 512 voxels = 1.367 mm, truncation 8 voxels); depth beyond 1.3 m
// (the seed's background cut) is not the head.
const marvis_tracking::TsdfParams kOurTsdf;
const double kVoxelM = double(kOurTsdf.size_m.minCoeff()) / kOurTsdf.resolution;
const double kTruncVoxels = kOurTsdf.truncation_voxels;
constexpr double kDepthMaxM = kPeerDepthMaxM;
constexpr double kDepthScale = 1000.0;

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
// CPU time of the process (all threads), ms: less sensitive than wall time to other work on
// the machine, though spinning OpenMP threads count too.
double cpuMs() { return 1000.0 * double(std::clock()) / CLOCKS_PER_SEC; }

struct BagInfo {
  std::string path, head, script;
};

// head and script from the sidecar generate_recording writes next to each bag.
BagInfo bagInfo(const std::string& bag) {
  BagInfo info{bag, sidecarValue(bag, "head"), sidecarValue(bag, "script")};
  if (info.head.empty() || info.script.empty())
    throw std::runtime_error("the sidecar of " + bag + " (written by generate_recording) names no head or script");
  return info;
}

struct TrueHead {
  marvis_render::Volume scanned;
  std::unique_ptr<HeadModel> model;
};

TrueHead loadTrueHead(const std::string& data, const std::string& name) {
  const HeadPreset* preset = findHeadPreset(name);
  if (!preset) throw std::runtime_error("unknown head '" + name + "'");
  TrueHead h;
  h.scanned = marvis_render::readVolume(data + "/volumes/" + preset->file);
  h.model = std::make_unique<HeadModel>(h.scanned, preset->iso, preset->anatomy);
  return h;
}

// ---------------------------------------------------------------- Open3D -----------------

struct Open3dFigures {
  std::string bag, head;
  int block_resolution = 0, frames = 0, threads = 0;
  std::vector<double> integrate_ms, raycast_ms, total_ms, total_cpu_ms;
  std::size_t blocks = 0;
  double raycast_valid_share = 0, raycast_depth_diff_mm = 0;  // sanity of the last ray cast
};

open3d::core::Tensor toTensor(const Eigen::Matrix4d& m) {
  std::vector<double> v(16);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) v[r * 4 + c] = m(r, c);
  return open3d::core::Tensor(v, {4, 4}, open3d::core::Float64);
}

// A continuous copy of an 8-bit or 16-bit image as an Open3D image (rows x cols x channels).
open3d::t::geometry::Image toO3dImage(const cv::Mat& image) {
  const open3d::core::Dtype dtype = image.depth() == CV_16U ? open3d::core::UInt16 : open3d::core::UInt8;
  open3d::core::Tensor t = open3d::core::Tensor::Empty({image.rows, image.cols, image.channels()}, dtype);
  const cv::Mat contiguous = image.isContinuous() ? image : image.clone();
  std::memcpy(t.GetDataPtr(), contiguous.data, contiguous.total() * contiguous.elemSize());
  return open3d::t::geometry::Image(t);
}

// A recording's frames with the depth restricted to the head as our segmentation restricts
// it while the model is built (the face's head box and depth band): the peers track the head
// that ours is given, not a body or a chair (--realism real) that does not turn with it.
class HeadFrames {
 public:
  explicit HeadFrames(const std::string& bag) : reader_(bag, {}, true, g_depth_pattern) {}
  bool next(RgbdFrame& f) {
    if (!reader_.next(f)) return false;
    if (!focal_set_) segmenter_.setFocalLength(float(f.fx)), focal_set_ = true;
    f.depth_mm = headOnlyDepthMm(segmenter_, f.rgb, f.depth_mm);
    return true;
  }

 private:
  BagFrameReader reader_;
  marvis_tracking::FaceSegmenter segmenter_;
  bool focal_set_ = false;
};

struct DepthFrames {
  std::vector<open3d::t::geometry::Image> depth;
  std::vector<cv::Mat> depth_mm;
  std::vector<Eigen::Isometry3d> camera_from_head;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  marvis::PinholeCameraf intrinsics;  // the same, as our library takes it
  int width = 0, height = 0;
};

DepthFrames readDepthFrames(const std::string& bag, int count) {
  HeadFrames reader(bag);
  DepthFrames f;
  RgbdFrame frame;
  while (int(f.depth.size()) < count && reader.next(frame)) {
    if (!frame.has_ground_truth) throw std::runtime_error(bag + ": frame without ground truth");
    f.depth.push_back(toO3dImage(frame.depth_mm));
    f.depth_mm.push_back(frame.depth_mm);
    f.camera_from_head.push_back(frame.camera_from_head_gt);
    f.K << frame.fx, 0, frame.cx, 0, frame.fy, frame.cy, 0, 0, 1;
    f.intrinsics = intrinsicsOf(frame);
    f.width = frame.width;
    f.height = frame.height;
  }
  if (int(f.depth.size()) < count)
    throw std::runtime_error(bag + " has fewer than " + std::to_string(count) + " frames");
  return f;
}

// Share of head pixels (input depth below the cut) the ray cast hits, and the median
// |ray-cast depth - input depth| there: proof that the grid holds the head.
void checkRaycast(const open3d::core::Tensor& depth_o3d, const cv::Mat& input_mm, Open3dFigures& fig) {
  const open3d::core::Tensor d = depth_o3d.To(open3d::core::Float32).Contiguous();
  const float* ray = static_cast<const float*>(d.GetDataPtr());
  std::vector<double> diff;
  int head = 0, hit = 0;
  for (int y = 0; y < input_mm.rows; ++y)
    for (int x = 0; x < input_mm.cols; ++x) {
      const int z = input_mm.at<std::uint16_t>(y, x);
      if (z == 0 || z > kDepthMaxM * 1000) continue;
      ++head;
      const float r = ray[y * input_mm.cols + x];
      if (r > 0) {
        ++hit;
        diff.push_back(std::abs(r * 1000.0 / kDepthScale - z));
      }
    }
  fig.raycast_valid_share = head ? double(hit) / head : 0;
  fig.raycast_depth_diff_mm = medianOf(diff);
}

Open3dFigures runOpen3d(const BagInfo& bag, const DepthFrames& frames, int block_resolution, int warmup) {
  namespace o3d = open3d;
  Open3dFigures fig;
  fig.bag = bag.path;
  fig.head = bag.head;
  fig.block_resolution = block_resolution;
  fig.threads = omp_get_max_threads();
  fig.frames = int(frames.depth.size());
  const o3d::core::Device cpu("CPU:0");
  o3d::t::geometry::VoxelBlockGrid grid({"tsdf", "weight"}, {o3d::core::Float32, o3d::core::Float32}, {{1}, {1}},
                                        float(kVoxelM), block_resolution, 40000, cpu);
  const Eigen::Matrix3d& k = frames.K;
  const o3d::core::Tensor K(std::vector<double>{k(0, 0), 0, k(0, 2), 0, k(1, 1), k(1, 2), 0, 0, 1}, {3, 3},
                            o3d::core::Float64);
  o3d::t::geometry::TensorMap last_cast("depth");
  for (int i = 0; i < fig.frames; ++i) {
    // Open3D's extrinsic maps world (here the head frame) to the camera.
    const o3d::core::Tensor T = toTensor(frames.camera_from_head[i].matrix());
    const auto t0 = Clock::now();
    const double c0 = cpuMs();
    const o3d::core::Tensor blocks =
        grid.GetUniqueBlockCoordinates(frames.depth[i], K, T, kDepthScale, kDepthMaxM, kTruncVoxels);
    grid.Integrate(blocks, frames.depth[i], K, T, kDepthScale, kDepthMaxM, kTruncVoxels);
    const double integrate = msSince(t0);
    const auto t1 = Clock::now();
    // As Open3D's dense SLAM does: cast through the blocks the frame touches; the weight
    // threshold grows with the frames fused (min(i, 3)).
    last_cast = grid.RayCast(blocks, K, T, frames.width, frames.height, {"depth", "vertex", "normal"}, kDepthScale,
                             0.1f, kDepthMaxM, std::min(float(i), 3.0f), kTruncVoxels);
    const double raycast = msSince(t1), cpu = cpuMs() - c0;
    if (i < warmup) continue;
    fig.total_cpu_ms.push_back(cpu);
    fig.integrate_ms.push_back(integrate);
    fig.raycast_ms.push_back(raycast);
    fig.total_ms.push_back(integrate + raycast);
  }
  fig.blocks = std::size_t(grid.GetHashMap().Size());
  checkRaycast(last_cast.at("depth"), frames.depth_mm.back(), fig);
  return fig;
}

// ---------------------------------------------------------------- FastICPOdometry --------

// Accuracy of a trajectory for one choice of the offset gt_from_est.
struct Accuracy {
  double ate_rmse_mm = 0, rot_rmse_deg = 0, overlay_rms_mm = 0, overlay_max_mm = 0;
};

Accuracy accuracy(const Poses& est, const Poses& gt, const Eigen::Isometry3d& gt_from_est,
                  const std::vector<Eigen::Vector3d>& skin, const std::vector<bool>& tracked) {
  Accuracy a;
  a.ate_rmse_mm = ateRmseMm(est, gt, gt_from_est, tracked);
  a.rot_rmse_deg = rotationRmseDeg(est, gt, gt_from_est, tracked);
  const std::vector<double> overlay = overlayErrorsMm(est, gt, gt_from_est, skin, tracked);
  a.overlay_rms_mm = rmsOf(overlay);
  a.overlay_max_mm = 0;
  for (double e : overlay)
    if (std::isfinite(e)) a.overlay_max_mm = std::max(a.overlay_max_mm, e);
  return a;
}

double trackedRatio(const std::vector<bool>& tracked) {
  return tracked.empty() ? 0.0 : double(std::count(tracked.begin(), tracked.end(), true)) / tracked.size();
}

using IcpParams = FastIcpParams;

struct IcpFigures {
  std::string bag, head, params;
  int frames = 0, failed = 0;
  std::vector<bool> tracked;
  std::vector<double> ms, cpu_ms;
  Accuracy from_truth;  // no offset: the chain starts at the true pose, so the frames coincide
                        // (the summary's figures: an alignment fixed by the frame's definition)
  Accuracy tum;         // diagnostic: offset by the TUM position alignment fitted on this sequence
  Accuracy by_poses;    // diagnostic: offset by the whole-pose alignment fitted on this sequence
  Eigen::Vector3d position_spread_mm = Eigen::Vector3d::Zero();
  double head_centre_rmse_mm = 0;  // |t_est - t_gt| in the camera frame, no offset
  double final_drift_mm = 0, final_drift_deg = 0;
  std::size_t skin_points = 0;
};

cv::Mat headDepthMetres(const cv::Mat& depth_mm) { return depthMetresWithin(depth_mm, kDepthMaxM); }

Eigen::Isometry3d toIsometry(const cv::Mat& Rt) {
  Eigen::Matrix4d m;
  cv::cv2eigen(Rt, m);
  Eigen::Isometry3d T;
  T.matrix() = m;
  return T;
}

IcpFigures runFastIcp(const BagInfo& bag, const TrueHead& truth, const IcpParams& p, int max_frames) {
  IcpFigures fig;
  fig.bag = bag.path;
  fig.head = bag.head;
  fig.params = p.name;
  HeadFrames reader(bag.path);
  RgbdFrame frame;
  cv::Ptr<cv::rgbd::FastICPOdometry> icp;
  cv::Ptr<cv::rgbd::OdometryFrame> previous;
  Poses est, gt;
  const cv::Mat no_image;
  while ((max_frames <= 0 || fig.frames < max_frames) && reader.next(frame)) {
    if (!frame.has_ground_truth) throw std::runtime_error(bag.path + ": frame without ground truth");
    if (!icp) icp = makeFastIcp(p, cv::Matx33d(frame.fx, 0, frame.cx, 0, frame.fy, frame.cy, 0, 0, 1));
    cv::Ptr<cv::rgbd::OdometryFrame> current =
        cv::rgbd::OdometryFrame::create(no_image, headDepthMetres(frame.depth_mm));
    gt.push_back(frame.camera_from_head_gt);
    // Timed: this frame's preparation (once) and the ICP against the previous frame.
    const auto t0 = Clock::now();
    const double c0 = cpuMs();
    icp->prepareFrameCache(current, cv::rgbd::OdometryFrame::CACHE_ALL);
    if (!previous) {
      est.push_back(frame.camera_from_head_gt);  // the chain starts at the true pose
      fig.tracked.push_back(true);
    } else {
      cv::Mat Rt;
      const bool ok = icp->compute(previous, current, Rt);
      fig.ms.push_back(msSince(t0));
      fig.cpu_ms.push_back(cpuMs() - c0);
      // Rt maps the previous frame's points onto the current one's, p_cur = Rt p_prev (as
      // checked against the truth): with the camera fixed that is the head's motion in the
      // camera frame, camera_from_head[i] = Rt * camera_from_head[i-1].
      if (ok)
        est.push_back(toIsometry(Rt) * est.back());
      else {
        ++fig.failed;
        est.push_back(est.back());
      }
      fig.tracked.push_back(ok);
    }
    previous = current;
    ++fig.frames;
  }
  if (fig.frames < 3) throw std::runtime_error(bag.path + ": too few frames for odometry");

  const std::vector<Eigen::Vector3d> skin = frontSkinPoints(*truth.model, truth.scanned, 3000);
  fig.skin_points = skin.size();
  fig.from_truth = accuracy(est, gt, Eigen::Isometry3d::Identity(), skin, fig.tracked);
  fig.tum = accuracy(est, gt, alignHeadFrames(est, gt, fig.tracked), skin, fig.tracked);
  fig.by_poses = accuracy(est, gt, alignHeadFramesByPoses(est, gt, fig.tracked), skin, fig.tracked);
  fig.position_spread_mm = positionSpreadMm(est);
  std::vector<double> centre;
  for (std::size_t i = 0; i < est.size(); ++i)
    if (fig.tracked[i]) centre.push_back(1000.0 * (est[i].translation() - gt[i].translation()).norm());
  fig.head_centre_rmse_mm = rmsOf(centre);
  const Eigen::Isometry3d drift = gt.back().inverse() * est.back();
  fig.final_drift_mm = 1000.0 * drift.translation().norm();
  fig.final_drift_deg = Eigen::AngleAxisd(drift.linear()).angle() * 180.0 / M_PI;
  return fig;
}

// ------------------------------------------- ours and Open3D, interleaved frame by frame --
// Integration + ray cast of the same depth (cut at 1.3 m) at the true poses, ours
// (marvis_tracking::TsdfVolume) and Open3D's VoxelBlockGrid in this process, alternating
// which goes first each frame, the same warm-up for both. Each casts the same region: the
// window the tracker casts (the live depth's bounds grown by 40 px; Open3D's through shifted
// intrinsics), and also the full image.
struct InterleavedFigures {
  std::string bag, head;
  int frames = 0, warmup = 0, block_resolution = 0;
  std::vector<double> ours_window_ms, ours_full_ms, open3d_window_ms, open3d_full_ms;
};

// The window grown to a width and height in multiples of 8 pixels (shifted back where it would
// leave the image, whose sides are). Open3D 0.16's RayCast reads its range map, made at 1/8 of
// the image by integer division, at (x / 8, y / 8): in a window of another size its last
// rows of pixels read past the map's end, and a ray given a garbage range marches for minutes.
cv::Rect inEights(cv::Rect window, const cv::Size& image) {
  auto grow = [](int& start, int& length, int limit) {
    length = std::min((length + 7) / 8 * 8, limit / 8 * 8);
    start = std::max(0, std::min(start, limit - length));
  };
  grow(window.x, window.width, image.width);
  grow(window.y, window.height, image.height);
  return window;
}

InterleavedFigures runInterleaved(const BagInfo& bag, const DepthFrames& frames, int block_resolution, int warmup) {
  namespace o3d = open3d;
  InterleavedFigures fig;
  fig.bag = bag.path;
  fig.head = bag.head;
  fig.frames = int(frames.depth.size());
  fig.warmup = warmup;
  fig.block_resolution = block_resolution;
  const o3d::core::Device cpu("CPU:0");
  o3d::t::geometry::VoxelBlockGrid grid({"tsdf", "weight"}, {o3d::core::Float32, o3d::core::Float32}, {{1}, {1}},
                                        float(kVoxelM), block_resolution, 40000, cpu);
  marvis_tracking::TsdfVolume ours(kOurTsdf);
  const Eigen::Matrix3d& k = frames.K;
  const marvis::PinholeCameraf& K = frames.intrinsics;
  auto o3dK = [&](double x0, double y0) {
    return o3d::core::Tensor(std::vector<double>{k(0, 0), 0, k(0, 2) - x0, 0, k(1, 1), k(1, 2) - y0, 0, 0, 1}, {3, 3},
                             o3d::core::Float64);
  };
  const o3d::core::Tensor K_full = o3dK(0, 0);
  marvis_tracking::ModelView view, full_view;
  for (int i = 0; i < fig.frames; ++i) {
    const cv::Mat depth_m = headDepthMetres(frames.depth_mm[std::size_t(i)]);
    const cv::Rect live = cv::boundingRect(depth_m > 0);
    const cv::Rect window = inEights(
        cv::Rect(live.x - 40, live.y - 40, live.width + 80, live.height + 80) & cv::Rect(0, 0, K.width, K.height),
        cv::Size(K.width, K.height));
    const Eigen::Isometry3f T = frames.camera_from_head[std::size_t(i)].cast<float>();
    const o3d::core::Tensor T_o3d = toTensor(frames.camera_from_head[std::size_t(i)].matrix());
    double ours_integrate = 0, ours_window = 0, ours_full = 0, o3d_integrate = 0, o3d_window = 0, o3d_full = 0;
    auto runOurs = [&]() {
      auto t0 = Clock::now();
      ours.integrate(depth_m, K, T);
      ours_integrate = msSince(t0);
      t0 = Clock::now();
      const bool have_view = view.depth.size() == depth_m.size();
      const cv::Mat ranges =
          marvis_tracking::rayRanges(depth_m(window), have_view ? view.depth(window) : cv::Mat(), 8, 0.05f, 0.006f);
      ours.rayCastInto(view, K, T, 0.2f, float(kDepthMaxM), window, ranges);
      ours_window = msSince(t0);
      t0 = Clock::now();
      ours.rayCastInto(full_view, K, T, 0.2f, float(kDepthMaxM), cv::Rect(), cv::Mat());
      ours_full = msSince(t0);
    };
    auto runOpen3d = [&]() {
      auto t0 = Clock::now();
      const o3d::core::Tensor blocks = grid.GetUniqueBlockCoordinates(frames.depth[std::size_t(i)], K_full, T_o3d,
                                                                      kDepthScale, kDepthMaxM, kTruncVoxels);
      grid.Integrate(blocks, frames.depth[std::size_t(i)], K_full, T_o3d, kDepthScale, kDepthMaxM, kTruncVoxels);
      o3d_integrate = msSince(t0);
      const float weight = std::min(float(i), 3.0f);
      t0 = Clock::now();
      grid.RayCast(blocks, o3dK(window.x, window.y), T_o3d, window.width, window.height, {"depth", "vertex", "normal"},
                   kDepthScale, 0.1f, kDepthMaxM, weight, kTruncVoxels);
      o3d_window = msSince(t0);
      t0 = Clock::now();
      grid.RayCast(blocks, K_full, T_o3d, frames.width, frames.height, {"depth", "vertex", "normal"}, kDepthScale, 0.1f,
                   kDepthMaxM, weight, kTruncVoxels);
      o3d_full = msSince(t0);
    };
    if (i % 2 == 0) {
      runOurs();
      runOpen3d();
    } else {
      runOpen3d();
      runOurs();
    }
    if (i < warmup) continue;
    fig.ours_window_ms.push_back(ours_integrate + ours_window);
    fig.ours_full_ms.push_back(ours_integrate + ours_full);
    fig.open3d_window_ms.push_back(o3d_integrate + o3d_window);
    fig.open3d_full_ms.push_back(o3d_integrate + o3d_full);
  }
  return fig;
}

// ---------------------------------------------------------------- Open3D dense SLAM ------
// The frame-to-model peer: Open3D's tensor slam::Model (VoxelBlockGrid, point-to-plane
// multi-scale odometry against the ray-cast model frame), run as ours is: the model fused on
// `scan` with its own tracking from the true first pose, then frozen (no more fusion) and
// `live` tracked against it, starting at the true first pose in its model frame (ours finds
// its start alone). Timed per live frame: the odometry and the model frame's ray cast, the
// work ours does per frame. Scored like ours: the alignment of its model frame to the true
// head frame fitted once on its scan.
// Open3D's default correspondence gate (OdometryLossParams::depth_outlier_trunc) and ours.
constexpr float kOpen3dDepthDiff = 0.07f, kOurDepthDiff = 0.01f;

struct SlamFigures {
  std::string scan_bag, live_bag, head, params, error;
  int scan_frames = 0, live_frames = 0;
  std::vector<double> track_ms, raycast_ms, total_ms, scan_step_ms;
  std::vector<bool> scan_tracked, tracked;
  Accuracy scan_accuracy, live;
  double head_centre_rmse_mm = 0;
};

Eigen::Isometry3d fromTensor(const open3d::core::Tensor& T) {
  const open3d::core::Tensor d = T.To(open3d::core::Float64).Contiguous();
  const double* v = static_cast<const double*>(d.GetDataPtr());
  Eigen::Isometry3d out;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) out.matrix()(r, c) = v[r * 4 + c];
  return out;
}

// Open3D's Model::TrackFrameToModel (RGBDOdometryMultiScale, point to plane, criteria
// {6, 3, 1} coarse to fine, its loss parameters), step by step through Open3D's public
// functions, because Debian's Open3D lacks IPP and its CPU FilterBilateral throws. The model
// frame's depth is smoothed for its normals as Open3D does (5 x 5, value sigma 5 m, so a
// Gaussian of sigma 10 px), here by a Gaussian normalised over the valid pixels.
open3d::t::geometry::Image smoothDepthForNormals(const open3d::t::geometry::Image& depth_m) {
  namespace o3d = open3d;
  const o3d::core::Tensor t = depth_m.AsTensor().Contiguous();
  const int rows = int(depth_m.GetRows()), cols = int(depth_m.GetCols());
  const cv::Mat d(rows, cols, CV_32FC1, const_cast<void*>(t.GetDataPtr()));
  cv::Mat valid = (d == d) & (d > 0), values;
  valid.convertTo(valid, CV_32FC1, 1.0 / 255);
  cv::Mat zeroed = d.clone();
  zeroed.setTo(0, valid == 0);
  cv::GaussianBlur(zeroed, values, cv::Size(5, 5), 10.0);
  cv::GaussianBlur(valid, valid, cv::Size(5, 5), 10.0);
  o3d::core::Tensor out = o3d::core::Tensor::Empty({rows, cols, 1}, o3d::core::Float32);
  cv::Mat smooth(rows, cols, CV_32FC1, out.GetDataPtr());
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x) {
      const float z = d.at<float>(y, x);
      smooth.at<float>(y, x) = std::isfinite(z) && z > 0 ? values.at<float>(y, x) / valid.at<float>(y, x) : NAN;
    }
  return o3d::t::geometry::Image(out);
}

open3d::t::pipelines::odometry::OdometryResult trackFrameToModel(const open3d::t::pipelines::slam::Frame& input,
                                                                 const open3d::t::pipelines::slam::Frame& raycast,
                                                                 float depth_diff) {
  namespace o3d = open3d;
  namespace odo = o3d::t::pipelines::odometry;
  const std::vector<int> iterations = {6, 3, 1};  // coarse to fine, Open3D's defaults
  const odo::OdometryLossParams loss(depth_diff);
  const int levels = int(iterations.size());
  o3d::t::geometry::Image source = input.GetDataAsImage("depth").ClipTransform(kDepthScale, 0, kDepthMaxM, NAN);
  o3d::t::geometry::Image target = raycast.GetDataAsImage("depth").ClipTransform(kDepthScale, 0, kDepthMaxM, NAN);
  o3d::core::Tensor K = raycast.GetIntrinsics().To(o3d::core::Float64).Clone();
  std::vector<o3d::core::Tensor> source_vertices(levels), target_vertices(levels), target_normals(levels), Ks(levels);
  for (int i = 0; i < levels; ++i) {
    const int level = levels - 1 - i;  // the finest first
    source_vertices[level] = source.CreateVertexMap(K, NAN).AsTensor();
    target_vertices[level] = target.CreateVertexMap(K, NAN).AsTensor();
    target_normals[level] = smoothDepthForNormals(target).CreateVertexMap(K, NAN).CreateNormalMap(NAN).AsTensor();
    Ks[level] = K.Clone();
    if (i != levels - 1) {
      source = source.PyrDownDepth(loss.depth_outlier_trunc_ * 2, NAN);
      target = target.PyrDownDepth(loss.depth_outlier_trunc_ * 2, NAN);
      K = K / 2;
      K[-1][-1] = 1;
    }
  }
  odo::OdometryResult result(o3d::core::Tensor::Eye(4, o3d::core::Float64, o3d::core::Device("CPU:0")), 0.0, 1.0);
  for (int i = 0; i < levels; ++i)
    for (int iter = 0; iter < iterations[std::size_t(i)]; ++iter) {
      const odo::OdometryResult delta = odo::ComputeOdometryResultPointToPlane(
          source_vertices[i], target_vertices[i], target_normals[i], Ks[i], result.transformation_,
          loss.depth_outlier_trunc_, loss.depth_huber_delta_);
      result.transformation_ = delta.transformation_.Matmul(result.transformation_);
      const bool converged = std::abs(result.fitness_ - delta.fitness_) / result.fitness_ < 1e-6 &&
                             std::abs(result.inlier_rmse_ - delta.inlier_rmse_) / result.inlier_rmse_ < 1e-6;
      if (converged) break;
      result.inlier_rmse_ = delta.inlier_rmse_;
      result.fitness_ = delta.fitness_;
    }
  return result;
}

int headPixels(const cv::Mat& depth_mm) { return cv::countNonZero((depth_mm > 0) & (depth_mm <= kDepthMaxM * 1000)); }

// One Open3D dense-SLAM pass over a recording; fuse = false keeps the model as it is.
void runSlamPass(open3d::t::pipelines::slam::Model& model, const std::string& bag, bool fuse, int& frame_id, Poses& est,
                 Poses& gt, std::vector<bool>& tracked, std::vector<double>* track_ms, std::vector<double>* raycast_ms,
                 std::vector<double>* step_ms, int max_frames, float depth_diff) {
  namespace o3d = open3d;
  HeadFrames reader(bag);
  RgbdFrame f;
  std::unique_ptr<o3d::t::pipelines::slam::Frame> input, raycast;
  const o3d::core::Device cpu("CPU:0");
  int n = 0;
  bool have_model_frame = false;
  while ((max_frames <= 0 || n < max_frames) && reader.next(f)) {
    if (!input) {
      const o3d::core::Tensor K(std::vector<double>{f.fx, 0, f.cx, 0, f.fy, f.cy, 0, 0, 1}, {3, 3}, o3d::core::Float64);
      input = std::make_unique<o3d::t::pipelines::slam::Frame>(f.height, f.width, K, cpu);
      raycast = std::make_unique<o3d::t::pipelines::slam::Frame>(f.height, f.width, K, cpu);
    }
    input->SetDataFromImage("depth", toO3dImage(f.depth_mm));
    input->SetDataFromImage("color", toO3dImage(f.rgb));
    gt.push_back(f.camera_from_head_gt);
    const auto t0 = Clock::now();
    bool ok = true;
    // Open3D casts only through the blocks the last fused frame touched; a frozen model takes
    // those this frame's depth touches at the pose it is cast from, as fusing it would.
    auto castModelFrame = [&]() {
      if (!fuse)
        model.frustum_block_coords_ = model.voxel_grid_.GetUniqueBlockCoordinates(
            input->GetDataAsImage("depth"), input->GetIntrinsics(), model.GetCurrentFramePose().Inverse().Contiguous(),
            kDepthScale, kDepthMaxM, kTruncVoxels);
      model.SynthesizeModelFrame(*raycast, kDepthScale, 0.1f, kDepthMaxM, kTruncVoxels, false);
    };
    if (!have_model_frame && !fuse) castModelFrame();  // from the caller's start pose
    const auto t1 = Clock::now();
    o3d::core::Tensor T = model.GetCurrentFramePose();
    if (n > 0 || !fuse) {
      // As Open3D's dense SLAM example: a frame whose odometry matches under a tenth of its
      // points, moves over 15 cm, or meets a singular system (which Open3D throws) keeps the
      // last pose and is not fused. The example's fitness is over the whole image, which a
      // head alone never fills: here it is over the pixels with depth within the cut.
      try {
        const auto result = trackFrameToModel(*input, *raycast, depth_diff);
        const double step_m = fromTensor(result.transformation_).translation().norm();
        ok = result.fitness_ * f.depth_mm.total() >= 0.1 * headPixels(f.depth_mm) && step_m < 0.15;
        if (ok) T = T.Matmul(result.transformation_);
      } catch (const std::exception&) {
        ok = false;
      }
    }
    const double track = msSince(t1);
    model.UpdateFramePose(++frame_id, T);
    if (fuse && ok) model.Integrate(*input, kDepthScale, kDepthMaxM, kTruncVoxels);
    const auto t2 = Clock::now();
    castModelFrame();
    have_model_frame = true;
    const double cast = msSince(t2);
    if (track_ms && n > 0) track_ms->push_back(track);
    if (raycast_ms && n > 0) raycast_ms->push_back(cast);
    if (step_ms) step_ms->push_back(msSince(t0));
    // Open3D's pose maps the camera into the model (world) frame; the head is the world here.
    est.push_back(fromTensor(T).inverse());
    tracked.push_back(ok);
    ++n;
  }
}

SlamFigures runOpen3dSlam(const BagInfo& scan, const BagInfo& live, const TrueHead& truth, int max_frames,
                          float depth_diff) {
  namespace o3d = open3d;
  SlamFigures fig;
  fig.scan_bag = scan.path;
  fig.live_bag = live.path;
  fig.head = scan.head;
  fig.params = depth_diff == kOpen3dDepthDiff ? "open3d" : "ours";
  const std::vector<Eigen::Vector3d> skin = frontSkinPoints(*truth.model, truth.scanned, 3000);
  try {
    BagFrameReader first_reader(scan.path, {}, true, g_depth_pattern);
    RgbdFrame first;
    if (!first_reader.next(first)) throw std::runtime_error(scan.path + " is empty");
    const o3d::core::Device cpu("CPU:0");
    o3d::t::pipelines::slam::Model model(float(kVoxelM), 16, 40000,
                                         toTensor(first.camera_from_head_gt.inverse().matrix()), cpu);
    int frame_id = -1;
    Poses scan_est, scan_gt, live_est, live_gt;
    runSlamPass(model, scan.path, true, frame_id, scan_est, scan_gt, fig.scan_tracked, nullptr, nullptr,
                &fig.scan_step_ms, max_frames, depth_diff);
    fig.scan_frames = int(scan_est.size());
    const Eigen::Isometry3d gt_from_est = alignHeadFrames(scan_est, scan_gt, fig.scan_tracked);
    fig.scan_accuracy = accuracy(scan_est, scan_gt, gt_from_est, skin, fig.scan_tracked);
    // The live pass starts at the true first pose, in the peer's model frame.
    BagFrameReader live_reader(live.path, {}, true, g_depth_pattern);
    RgbdFrame live_first;
    if (!live_reader.next(live_first)) throw std::runtime_error(live.path + " is empty");
    const Eigen::Isometry3d camera_from_est = live_first.camera_from_head_gt * gt_from_est;
    model.UpdateFramePose(++frame_id, toTensor(camera_from_est.inverse().matrix()));
    runSlamPass(model, live.path, false, frame_id, live_est, live_gt, fig.tracked, &fig.track_ms, &fig.raycast_ms,
                nullptr, max_frames, depth_diff);
    fig.live_frames = int(live_est.size());
    for (std::size_t i = 0; i < fig.track_ms.size(); ++i) fig.total_ms.push_back(fig.track_ms[i] + fig.raycast_ms[i]);
    fig.live = accuracy(live_est, live_gt, gt_from_est, skin, fig.tracked);
    std::vector<double> centre;
    for (std::size_t i = 0; i < live_est.size(); ++i)
      if (fig.tracked[i])
        centre.push_back(1000.0 *
                         ((live_est[i] * gt_from_est.inverse()).translation() - live_gt[i].translation()).norm());
    fig.head_centre_rmse_mm = rmsOf(centre);
  } catch (const std::exception& e) {
    fig.error = e.what();
    std::cerr << "bench_tracking_peers: Open3D dense SLAM on " << scan.head << " failed: " << e.what() << "\n";
  }
  return fig;
}

// ---------------------------------------------------------------- output -----------------

std::string jsonList(const std::vector<std::string>& items, const std::string& indent) {
  std::string s = "[";
  for (std::size_t i = 0; i < items.size(); ++i) s += (i ? ",\n" : "\n") + indent + items[i];
  return s + (items.empty() ? "]" : "\n" + indent.substr(2) + "]");
}

std::string json(const Open3dFigures& f) {
  std::ostringstream s;
  s << "{\"bag\": \"" << f.bag << "\", \"head\": \"" << f.head << "\", \"block_resolution\": " << f.block_resolution
    << ", \"threads\": " << f.threads << ", \"frames\": " << f.frames << ", \"timed_frames\": " << f.total_ms.size()
    << ", \"integrate_ms_median\": " << medianOf(f.integrate_ms)
    << ", \"raycast_ms_median\": " << medianOf(f.raycast_ms)
    << ", \"integrate_raycast_ms_median\": " << medianOf(f.total_ms)
    << ", \"integrate_raycast_cpu_ms_median\": " << medianOf(f.total_cpu_ms) << ", \"blocks\": " << f.blocks
    << ", \"raycast_hit_share\": " << f.raycast_valid_share
    << ", \"raycast_depth_diff_mm_median\": " << f.raycast_depth_diff_mm << "}";
  return s.str();
}

std::string json(const Accuracy& a) {
  std::ostringstream s;
  s << "{\"ate_rmse_mm\": " << a.ate_rmse_mm << ", \"rot_rmse_deg\": " << a.rot_rmse_deg
    << ", \"overlay_rms_mm\": " << a.overlay_rms_mm << ", \"overlay_max_mm\": " << a.overlay_max_mm << "}";
  return s.str();
}

std::string json(const IcpFigures& f) {
  std::ostringstream s;
  s << "{\"bag\": \"" << f.bag << "\", \"head\": \"" << f.head << "\", \"parameters\": \"" << f.params
    << "\", \"frames\": " << f.frames << ", \"failed\": " << f.failed
    << ", \"tracked_ratio\": " << trackedRatio(f.tracked) << ", \"ms_median\": " << medianOf(f.ms)
    << ", \"cpu_ms_median\": " << medianOf(f.cpu_ms) << ", \"ate_rmse_mm\": " << f.from_truth.ate_rmse_mm
    << ", \"rot_rmse_deg\": " << f.from_truth.rot_rmse_deg << ", \"overlay_rms_mm\": " << f.from_truth.overlay_rms_mm
    << ", \"overlay_max_mm\": " << f.from_truth.overlay_max_mm
    << ",\n      \"diagnostic_self_aligned_tum\": " << json(f.tum)
    << ",\n      \"diagnostic_self_aligned_by_poses\": " << json(f.by_poses) << ",\n      \"position_spread_mm\": ["
    << f.position_spread_mm(0) << ", " << f.position_spread_mm(1) << ", " << f.position_spread_mm(2)
    << "], \"head_centre_rmse_mm\": " << f.head_centre_rmse_mm << ", \"final_drift_mm\": " << f.final_drift_mm
    << ", \"final_drift_deg\": " << f.final_drift_deg << ", \"skin_points\": " << f.skin_points << "}";
  return s.str();
}

std::string json(const SlamFigures& f) {
  std::ostringstream s;
  s << "{\"scan_bag\": \"" << f.scan_bag << "\", \"live_bag\": \"" << f.live_bag << "\", \"head\": \"" << f.head
    << "\", \"error\": \"" << f.error << "\", \"scan_frames\": " << f.scan_frames
    << ", \"scan_tracked_ratio\": " << trackedRatio(f.scan_tracked)
    << ", \"scan_step_ms_median\": " << medianOf(f.scan_step_ms) << ", \"scan_accuracy\": " << json(f.scan_accuracy)
    << ",\n      \"live_frames\": " << f.live_frames << ", \"live_tracked_ratio\": " << trackedRatio(f.tracked)
    << ", \"track_ms_median\": " << medianOf(f.track_ms) << ", \"raycast_ms_median\": " << medianOf(f.raycast_ms)
    << ", \"track_raycast_ms_median\": " << medianOf(f.total_ms) << ", \"live\": " << json(f.live)
    << ", \"head_centre_rmse_mm\": " << f.head_centre_rmse_mm << "}";
  return s.str();
}

void printIcpRow(const IcpFigures& f, const char* note) {
  std::printf("%-28s %-8s %6d %6d %7.2f", f.bag.c_str(), f.params.c_str(), f.frames, f.failed, medianOf(f.ms));
  for (const Accuracy* a : {&f.from_truth, &f.tum, &f.by_poses})
    std::printf(" | %8.3f %6.3f %8.3f", a->ate_rmse_mm, a->rot_rmse_deg, a->overlay_rms_mm);
  std::printf(" | %9.3f %4.0f %4.0f %4.0f%s\n", f.head_centre_rmse_mm, f.position_spread_mm(0), f.position_spread_mm(1),
              f.position_spread_mm(2), note);
}

double loadAverage() {
  double load[1] = {0};
  return getloadavg(load, 1) == 1 ? load[0] : -1.0;
}

std::vector<double> pooled(const std::vector<Open3dFigures>& figs, std::vector<double> Open3dFigures::*what) {
  std::vector<double> all;
  for (const auto& f : figs) all.insert(all.end(), (f.*what).begin(), (f.*what).end());
  return all;
}

}  // namespace

int main(int argc, char** argv) {
  std::string out = "build/bench/tracking_peers.json", data = "../shared/data";
  int o3d_frames = 60, warmup = 5, icp_frames = 0, icp_scan_frames = 60, slam_frames = 0;
  bool slam = true, interleave = true;
  IcpParams icp_params, icp_defaults = openCvDefaultFastIcpParams();
  std::vector<std::string> bags;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc)
      out = argv[++i];
    else if (a == "--data" && i + 1 < argc)
      data = argv[++i];
    else if (a == "--o3d-frames" && i + 1 < argc)
      o3d_frames = std::stoi(argv[++i]);
    else if (a == "--icp-frames" && i + 1 < argc)
      icp_frames = std::stoi(argv[++i]);
    else if (a == "--icp-scan-frames" && i + 1 < argc)
      icp_scan_frames = std::stoi(argv[++i]);
    else if (a == "--icp-max-dist-mm" && i + 1 < argc)
      icp_params.max_dist_diff_m = std::stod(argv[++i]) / 1000.0;
    else if (a == "--icp-angle-deg" && i + 1 < argc)
      icp_params.angle_threshold_deg = std::stod(argv[++i]);
    else if (a == "--icp-iterations" && i + 1 < argc) {  // fine,middle,coarse
      icp_params.iterations.clear();
      std::istringstream list(argv[++i]);
      for (std::string n; std::getline(list, n, ',');) icp_params.iterations.push_back(std::stoi(n));
      if (icp_params.iterations.size() != 3) {
        bags.clear();
        break;
      }
    } else if (a == "--warmup" && i + 1 < argc)
      warmup = std::stoi(argv[++i]);
    else if (a == "--slam-frames" && i + 1 < argc)
      slam_frames = std::stoi(argv[++i]);
    else if (a == "--no-slam")
      slam = false;
    else if (a == "--interleaved")  // the default; kept for the commands written before
      interleave = true;
    else if (a == "--no-interleaved")
      interleave = false;
    else if (a == "--depth-pattern" && i + 1 < argc) {
      auto loaded = marvis_tracking::loadDepthPattern(argv[++i]);
      if (!loaded) {
        std::cerr << "bench_tracking_peers: " << loaded.error() << "\n";
        return 2;
      }
      g_depth_pattern = loaded.value();
    }
    else if (!a.empty() && a[0] == '-') {
      bags.clear();
      break;
    } else
      bags.push_back(a);
  }
  if (bags.empty() || o3d_frames <= warmup) {
    std::cerr << "usage: bench_tracking_peers [--data DIR] [--out JSON] [--o3d-frames N (60)] [--warmup N (5)]\n"
                 "                            [--icp-frames N (0 = all)] [--icp-scan-frames N (60, 0 = none)]\n"
                 "                            [--icp-max-dist-mm D (10)] [--icp-angle-deg A (20)]\n"
                 "                            [--icp-iterations FINE,MID,COARSE (10,5,4)]\n"
                 "                            [--slam-frames N (0 = all)] [--no-slam] [--no-interleaved]\n"
                 "                            [--depth-pattern FILE (calibrate_depth_pattern's)]\n"
                 "                            SCAN_OR_LIVE_BAG...\n";
    return 2;
  }
  try {
    open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Warning);
    const double load_start = loadAverage();    // timings are only as good as the machine is quiet
    std::vector<Open3dFigures> o3d[2];          // block resolution 8, 16
    std::vector<Open3dFigures> o3d_one_thread;  // block resolution 8 on one OpenMP thread
    std::vector<IcpFigures> icp, icp_default, icp_scan;
    std::vector<SlamFigures> slams;
    std::vector<InterleavedFigures> interleaved;
    std::map<std::string, BagInfo> scan_of_head;
    for (const std::string& path : bags) {
      const BagInfo bag = bagInfo(path);
      if (bag.script == "scan") scan_of_head[bag.head] = bag;
      if (bag.script == "scan") {
        const DepthFrames frames = readDepthFrames(path, o3d_frames);
        for (int r = 0; r < 2; ++r) o3d[r].push_back(runOpen3d(bag, frames, r ? 16 : 8, warmup));
        // The summary's comparison: ours and Open3D in this process, frame by frame.
        if (interleave) interleaved.push_back(runInterleaved(bag, frames, 8, warmup));
        // One thread as well: OpenMP's spinning threads are slowed down many times over when
        // other work shares the cores, a single thread is not (details only).
        const int threads = omp_get_max_threads();
        omp_set_num_threads(1);
        o3d_one_thread.push_back(runOpen3d(bag, frames, 8, warmup));
        omp_set_num_threads(threads);
        // The setting of the earlier measurement: FastICPOdometry on the first frames of a scan.
        if (icp_scan_frames > 0)
          icp_scan.push_back(runFastIcp(bag, loadTrueHead(data, bag.head), icp_params, icp_scan_frames));
      } else if (bag.script == "live") {
        const TrueHead truth = loadTrueHead(data, bag.head);
        // Both parameter sets on the same frames, one after the other.
        icp.push_back(runFastIcp(bag, truth, icp_params, icp_frames));
        icp_default.push_back(runFastIcp(bag, truth, icp_defaults, icp_frames));
        const auto scan = scan_of_head.find(bag.head);
        if (slam && scan != scan_of_head.end())
          for (float gate : {kOpen3dDepthDiff, kOurDepthDiff})
            slams.push_back(runOpen3dSlam(scan->second, bag, truth, slam_frames, gate));
        else if (slam)
          std::cerr << "bench_tracking_peers: no scan of " << bag.head
                    << " before its live recording: no dense SLAM peer\n";
      } else {
        std::cerr << "bench_tracking_peers: skipping " << path << " (script " << bag.script << ", not scan or live)\n";
      }
    }

    std::printf(
        "\nOpen3D 0.16 VoxelBlockGrid on CPU:0, voxel %.3f mm, truncation %.0f voxels, first %d frames (%d warm-up)\n",
        kVoxelM * 1000, kTruncVoxels, o3d_frames, warmup);
    std::printf("%-34s %6s %7s %11s %11s %11s %8s %9s %9s\n", "recording", "block", "threads", "integr. ms",
                "raycast ms", "sum ms", "blocks", "hit share", "|dz| mm");
    for (const auto* figs : {&o3d[0], &o3d[1], &o3d_one_thread})
      for (const auto& f : *figs)
        std::printf("%-34s %6d %7d %11.2f %11.2f %11.2f %8zu %9.3f %9.3f%s\n", f.bag.c_str(), f.block_resolution,
                    f.threads, medianOf(f.integrate_ms), medianOf(f.raycast_ms), medianOf(f.total_ms), f.blocks,
                    f.raycast_valid_share, f.raycast_depth_diff_mm,
                    figs == &o3d_one_thread ? "  (not in the summary)" : "");
    int best = 0;
    if (!o3d[0].empty() &&
        medianOf(pooled(o3d[1], &Open3dFigures::total_ms)) < medianOf(pooled(o3d[0], &Open3dFigures::total_ms)))
      best = 1;

    std::printf(
        "\nOpenCV FastICPOdometry (frame to frame, each frame prepared once), depth cut at %.1f m;\n"
        "  ours: iterations {%d,%d,%d} fine to coarse, %.0f mm, %.0f deg; opencv: OpenCV's defaults\n",
        kDepthMaxM, icp_params.iterations[0], icp_params.iterations[1], icp_params.iterations[2],
        icp_params.max_dist_diff_m * 1000, icp_params.angle_threshold_deg);
    std::printf("%-28s %-8s %6s %6s %7s | %-24s | %-24s | %-24s | %9s %13s\n", "recording", "params", "frames",
                "failed", "ms", "from truth ATE rot ovl", "self-TUM ATE rot ovl", "self-poses ATE rot ovl", "centre mm",
                "spread mm");
    // The summary's figures: worst head, the frame fixed by the true start (no fitted offset),
    // errors over the frames the odometry did not report as failed.
    struct IcpSummary {
      double ate = 0, rot = 0, overlay = 0, centre = 0, tracked = 1;
      int failed = 0;
      std::vector<double> ms;
    };
    auto summarise = [](const std::vector<IcpFigures>& figs) {
      IcpSummary w;
      for (const auto& f : figs) {
        w.ate = std::max(w.ate, f.from_truth.ate_rmse_mm);
        w.rot = std::max(w.rot, f.from_truth.rot_rmse_deg);
        w.overlay = std::max(w.overlay, f.from_truth.overlay_rms_mm);
        w.centre = std::max(w.centre, f.head_centre_rmse_mm);
        w.tracked = std::min(w.tracked, trackedRatio(f.tracked));
        w.failed += f.failed;
        w.ms.insert(w.ms.end(), f.ms.begin(), f.ms.end());
      }
      return w;
    };
    for (const auto& f : icp_scan) printIcpRow(f, "  (scan start, not in the summary)");
    for (const auto* figs : {&icp, &icp_default})
      for (const auto& f : *figs) printIcpRow(f, "");
    const IcpSummary ours_params = summarise(icp), opencv_params = summarise(icp_default),
                     scan_start = summarise(icp_scan);

    std::printf(
        "\nOpen3D tensor slam::Model (frame to model): fused on scan with its own tracking, frozen, live tracked\n");
    std::printf("%-10s %-6s %8s %8s %10s | %9s %9s %9s %9s | %9s %9s %9s %9s\n", "head", "params", "scan fr",
                "scan trk", "scan ATE", "live trk", "track ms", "cast ms", "sum ms", "ATE mm", "rot deg", "ovl mm",
                "centre");
    struct SlamSummary {
      double ate = 0, rot = 0, overlay = 0, centre = 0, tracked = 1;
      std::vector<double> ms;
      bool ok = false;
    };
    std::map<std::string, SlamSummary> slam_by_params;
    for (const auto& f : slams) {
      SlamSummary& w = slam_by_params[f.params];
      if (w.ms.empty() && w.ate == 0) w.ok = true;
      if (!f.error.empty()) {
        w.ok = false;
        std::printf("%-10s failed: %s\n", f.head.c_str(), f.error.c_str());
        continue;
      }
      std::printf("%-10s %-6s %8d %8.3f %10.3f | %9.3f %9.2f %9.2f %9.2f | %9.3f %9.3f %9.3f %9.3f\n", f.head.c_str(),
                  f.params.c_str(), f.scan_frames, trackedRatio(f.scan_tracked), f.scan_accuracy.ate_rmse_mm,
                  trackedRatio(f.tracked), medianOf(f.track_ms), medianOf(f.raycast_ms), medianOf(f.total_ms),
                  f.live.ate_rmse_mm, f.live.rot_rmse_deg, f.live.overlay_rms_mm, f.head_centre_rmse_mm);
      w.ate = std::max(w.ate, f.live.ate_rmse_mm);
      w.rot = std::max(w.rot, f.live.rot_rmse_deg);
      w.overlay = std::max(w.overlay, f.live.overlay_rms_mm);
      w.centre = std::max(w.centre, f.head_centre_rmse_mm);
      w.tracked = std::min(w.tracked, trackedRatio(f.tracked));
      w.ms.insert(w.ms.end(), f.total_ms.begin(), f.total_ms.end());
    }

    std::ofstream js(out);
    if (!js) throw std::runtime_error("cannot write " + out);
    auto number = [](double v) { return std::isfinite(v) ? std::to_string(v) : std::string("null"); };
    js << "{\n  \"summary\": {\n";
    if (!o3d[0].empty())
      js << "    \"open3d_integrate_ms_median\": " << number(medianOf(pooled(o3d[best], &Open3dFigures::integrate_ms)))
         << ",\n    \"open3d_raycast_ms_median\": " << number(medianOf(pooled(o3d[best], &Open3dFigures::raycast_ms)))
         << ",\n    \"open3d_integrate_raycast_" << (interleaved.empty() ? "" : "alone_")
         << "ms_median\": " << number(medianOf(pooled(o3d[best], &Open3dFigures::total_ms)))
         << ",\n    \"open3d_block_resolution\": " << (best ? 16 : 8) << ",\n";
    if (!interleaved.empty()) {
      // The comparison the summary makes (open3d_integrate_raycast_ms_median against ours): the
      // same process, frames, region and warm-up. Open3D alone, full image: *_alone_*.
      std::vector<double> ow, of, tw, tf;
      for (const auto& f : interleaved) {
        ow.insert(ow.end(), f.ours_window_ms.begin(), f.ours_window_ms.end());
        of.insert(of.end(), f.ours_full_ms.begin(), f.ours_full_ms.end());
        tw.insert(tw.end(), f.open3d_window_ms.begin(), f.open3d_window_ms.end());
        tf.insert(tf.end(), f.open3d_full_ms.begin(), f.open3d_full_ms.end());
      }
      js << "    \"integrate_raycast_ms_median_interleaved\": " << number(medianOf(ow))
         << ",\n    \"integrate_raycast_full_image_ms_median_interleaved\": " << number(medianOf(of))
         << ",\n    \"open3d_integrate_raycast_ms_median\": " << number(medianOf(tw))
         << ",\n    \"open3d_integrate_raycast_full_image_ms_median_interleaved\": " << number(medianOf(tf)) << ",\n";
      std::printf(
          "\nOurs and Open3D (block 8) interleaved frame by frame, integration + ray cast, median ms:\n"
          "%-34s %12s %12s %12s %12s\n",
          "recording", "ours window", "Open3D window", "ours full", "Open3D full");
      for (const auto& f : interleaved)
        std::printf("%-34s %12.2f %12.2f %12.2f %12.2f\n", f.bag.c_str(), medianOf(f.ours_window_ms),
                    medianOf(f.open3d_window_ms), medianOf(f.ours_full_ms), medianOf(f.open3d_full_ms));
    }
    if (!icp.empty()) {
      auto icpKeys = [&](const std::string& prefix, const IcpSummary& w) {
        js << "    \"" << prefix << "ms_median\": " << number(medianOf(w.ms)) << ",\n    \"" << prefix
           << "ate_rmse_mm\": " << number(w.ate) << ",\n    \"" << prefix << "rot_rmse_deg\": " << number(w.rot)
           << ",\n    \"" << prefix << "overlay_rms_mm\": " << number(w.overlay) << ",\n    \"" << prefix
           << "head_centre_rmse_mm\": " << number(w.centre) << ",\n    \"" << prefix << "failed_frames\": " << w.failed
           << ",\n    \"" << prefix << "tracked_ratio_min\": " << number(w.tracked) << ",\n";
      };
      icpKeys("opencv_fasticp_", ours_params);
      icpKeys("opencv_fasticp_default_", opencv_params);
      if (!icp_scan.empty()) js << "    \"opencv_fasticp_scan_start_ate_rmse_mm\": " << number(scan_start.ate) << ",\n";
    }
    // The frame-to-model peer with Open3D's defaults; with our gate as well.
    js << "    \"frame_to_model_peer\": \"open3d_slam_model\"";
    for (const auto& [params, w] : slam_by_params) {
      const std::string prefix = params == "open3d" ? "frame_to_model_peer_" : "frame_to_model_peer_ours_params_";
      js << ",\n    \"" << prefix << "ate_rmse_mm\": " << number(w.ok ? w.ate : NAN) << ",\n    \"" << prefix
         << "rot_rmse_deg\": " << number(w.ok ? w.rot : NAN) << ",\n    \"" << prefix
         << "overlay_rms_mm\": " << number(w.ok ? w.overlay : NAN) << ",\n    \"" << prefix
         << "head_centre_rmse_mm\": " << number(w.ok ? w.centre : NAN) << ",\n    \"" << prefix
         << "tracked_ratio_min\": " << number(w.ok ? w.tracked : NAN) << ",\n    \"" << prefix
         << "ms_median\": " << number(w.ok ? medianOf(w.ms) : NAN);
    }
    js << "\n";
    js << "  },\n  \"settings\": {\"voxel_size_m\": " << kVoxelM << ", \"trunc_voxel_multiplier\": " << kTruncVoxels
       << ", \"depth_max_m\": " << kDepthMaxM << ", \"depth_scale\": " << kDepthScale
       << ", \"open3d_frames\": " << o3d_frames << ", \"open3d_warmup_frames\": " << warmup
       << ", \"fasticp\": {\"max_dist_diff_m\": " << icp_params.max_dist_diff_m
       << ", \"angle_threshold_deg\": " << icp_params.angle_threshold_deg
       << ", \"sigma_depth_m\": " << icp_params.sigma_depth_m
       << ", \"sigma_spatial_px\": " << icp_params.sigma_spatial_px << ", \"kernel_size\": " << icp_params.kernel_size
       << ", \"iterations_fine_to_coarse\": [" << icp_params.iterations[0] << ", " << icp_params.iterations[1] << ", "
       << icp_params.iterations[2] << "]}, \"load_average_1min\": [" << load_start << ", " << loadAverage() << "]},\n";
    std::vector<std::string> items;
    for (const auto& figs : o3d)
      for (const auto& f : figs) items.push_back(json(f));
    js << "  \"open3d\": " << jsonList(items, "    ") << ",\n";
    items.clear();
    for (const auto& f : o3d_one_thread) items.push_back(json(f));
    js << "  \"open3d_one_thread\": " << jsonList(items, "    ") << ",\n";
    items.clear();
    for (const auto* figs : {&icp, &icp_default})
      for (const auto& f : *figs) items.push_back(json(f));
    js << "  \"opencv_fasticp\": " << jsonList(items, "    ") << ",\n";
    items.clear();
    for (const auto& f : slams) items.push_back(json(f));
    js << "  \"open3d_slam_model\": " << jsonList(items, "    ") << ",\n";
    items.clear();
    for (const auto& f : icp_scan) items.push_back(json(f));
    js << "  \"opencv_fasticp_scan_start\": " << jsonList(items, "    ") << "\n}\n";
    std::printf("\nload average (1 min) at start and end: %.2f %.2f\nwrote %s\n", load_start, loadAverage(),
                out.c_str());
  } catch (const std::exception& e) {
    std::cerr << "bench_tracking_peers: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
