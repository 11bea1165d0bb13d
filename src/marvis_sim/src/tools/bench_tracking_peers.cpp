// bench_tracking_peers: the peer systems the tracking benchmark is compared against, run on
// the same recordings, voxel size and truncation as marvis_tracking's KinectFusion.
//  - Open3D 0.16 (Debian), tensor VoxelBlockGrid on CPU:0: integration of the depth at the
//    ground-truth poses and ray casting of depth, vertices and normals, per frame, over the
//    first --o3d-frames frames of each `scan` recording (after --warmup frames); both block
//    resolutions 8 and 16, the faster one (integrate + ray cast) goes into the summary.
//  - OpenCV 4.6 contrib cv::rgbd::FastICPOdometry (KinFu's frame-to-frame ICP) on each `live`
//    recording, depth in metres cut at 1.3 m so that the head alone remains: time per frame
//    and the chained trajectory against the ground truth (trajectory_metrics).
//    Also, as the issue measured it before, FastICPOdometry on the first --icp-scan-frames
//    frames of each scan (details only).
// Usage: bench_tracking_peers [--data DIR] [--out JSON] [--o3d-frames N] [--icp-frames N]
//                             [--icp-scan-frames N] BAG...
// Each bag's sidecar (<bag>.yaml) names its head and script.
#include "marvis_render/volume_io.hpp"
#include "marvis_sim/bag_frames.hpp"
#include "marvis_sim/recording.hpp"
#include "marvis_sim/trajectory_metrics.hpp"
#include "marvis_tracking/tsdf_volume.hpp"

#include <omp.h>
#include <open3d/core/Tensor.h>
#include <open3d/t/geometry/Image.h>
#include <open3d/t/geometry/VoxelBlockGrid.h>
#include <opencv2/core/eigen.hpp>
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
#include <sstream>
#include <stdexcept>
#include <vector>

using namespace marvis_sim;

namespace {

// The reference model's settings, taken from marvis_tracking::TsdfParams so that the peers
// follow ours (0.7 m over 512 voxels = 1.367 mm, truncation 8 voxels); depth beyond 1.3 m
// (the seed's background cut) is not the head.
const marvis_tracking::TsdfParams kOurTsdf;
const double kVoxelM = double(kOurTsdf.size_m.minCoeff()) / kOurTsdf.resolution;
const double kTruncVoxels = kOurTsdf.truncation_voxels;
constexpr double kDepthMaxM = 1.3;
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
  BagInfo info{bag, "", ""};
  const std::string sidecar = bag.substr(0, bag.size() - (bag.size() > 4 && bag.substr(bag.size() - 4) == ".bag" ? 4 : 0)) + ".yaml";
  std::ifstream in(sidecar);
  if (!in) throw std::runtime_error("no sidecar " + sidecar + " (written by generate_recording) for " + bag);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("head: ", 0) == 0) info.head = line.substr(6);
    if (line.rfind("script: ", 0) == 0) info.script = line.substr(8);
  }
  if (info.head.empty() || info.script.empty()) throw std::runtime_error(sidecar + " names no head or script");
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

open3d::t::geometry::Image toO3dDepth(const cv::Mat& depth_mm) {
  open3d::core::Tensor t = open3d::core::Tensor::Empty({depth_mm.rows, depth_mm.cols, 1}, open3d::core::UInt16);
  const cv::Mat contiguous = depth_mm.isContinuous() ? depth_mm : depth_mm.clone();
  std::memcpy(t.GetDataPtr(), contiguous.data, contiguous.total() * sizeof(std::uint16_t));
  return open3d::t::geometry::Image(t);
}

struct DepthFrames {
  std::vector<open3d::t::geometry::Image> depth;
  std::vector<cv::Mat> depth_mm;
  std::vector<Eigen::Isometry3d> camera_from_head;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  int width = 0, height = 0;
};

DepthFrames readDepthFrames(const std::string& bag, int count) {
  BagFrameReader reader(bag);
  DepthFrames f;
  RgbdFrame frame;
  while (int(f.depth.size()) < count && reader.next(frame)) {
    if (!frame.has_ground_truth) throw std::runtime_error(bag + ": frame without ground truth");
    f.depth.push_back(toO3dDepth(frame.depth_mm));
    f.depth_mm.push_back(frame.depth_mm);
    f.camera_from_head.push_back(frame.camera_from_head_gt);
    f.K << frame.fx, 0, frame.cx, 0, frame.fy, frame.cy, 0, 0, 1;
    f.width = frame.width;
    f.height = frame.height;
  }
  if (int(f.depth.size()) < count) throw std::runtime_error(bag + " has fewer than " + std::to_string(count) + " frames");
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
      if (r > 0) { ++hit; diff.push_back(std::abs(r * 1000.0 / kDepthScale - z)); }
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
                  const std::vector<Eigen::Vector3d>& skin) {
  Accuracy a;
  a.ate_rmse_mm = ateRmseMm(est, gt, gt_from_est);
  a.rot_rmse_deg = rotationRmseDeg(est, gt, gt_from_est);
  const std::vector<double> overlay = overlayErrorsMm(est, gt, gt_from_est, skin);
  a.overlay_rms_mm = rmsOf(overlay);
  a.overlay_max_mm = *std::max_element(overlay.begin(), overlay.end());
  return a;
}

// FastICPOdometry's parameters: KinFu's defaults except the correspondence gates, tightened
// for a head at 0.7 m moving a few mm per frame (the gates our ICP uses, SPEC section 3).
struct IcpParams {
  double max_dist_diff_m = 0.01;
  double angle_threshold_deg = 20;
  double sigma_depth_m = 0.04, sigma_spatial_px = 4.5;
  int kernel_size = 7;
  std::vector<int> iterations = {10, 5, 4};  // finest level first
};

struct IcpFigures {
  std::string bag, head;
  int frames = 0, failed = 0;
  std::vector<double> ms, cpu_ms;
  Accuracy tum;         // offset by the TUM position alignment (the summary's figures)
  Accuracy by_poses;    // offset by the whole-pose alignment
  Accuracy from_truth;  // no offset: the chain starts at the true pose, so the frames coincide
  Eigen::Vector3d position_spread_mm = Eigen::Vector3d::Zero();
  double head_centre_rmse_mm = 0;  // |t_est - t_gt| in the camera frame, no offset
  double final_drift_mm = 0, final_drift_deg = 0;
  std::size_t skin_points = 0;
};

// Metres with everything beyond the cut removed (0 = no reading), as FastICPOdometry wants.
cv::Mat headDepthMetres(const cv::Mat& depth_mm) {
  cv::Mat m(depth_mm.size(), CV_32FC1);
  for (int y = 0; y < depth_mm.rows; ++y)
    for (int x = 0; x < depth_mm.cols; ++x) {
      const float z = depth_mm.at<std::uint16_t>(y, x) * 0.001f;
      m.at<float>(y, x) = z <= kDepthMaxM ? z : 0.0f;
    }
  return m;
}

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
  BagFrameReader reader(bag.path);
  RgbdFrame frame;
  cv::Ptr<cv::rgbd::FastICPOdometry> icp;
  cv::Ptr<cv::rgbd::OdometryFrame> previous;
  Poses est, gt;
  const cv::Mat no_image;
  while ((max_frames <= 0 || fig.frames < max_frames) && reader.next(frame)) {
    if (!frame.has_ground_truth) throw std::runtime_error(bag.path + ": frame without ground truth");
    if (!icp) {
      const cv::Matx33d K(frame.fx, 0, frame.cx, 0, frame.fy, frame.cy, 0, 0, 1);
      icp = cv::rgbd::FastICPOdometry::create(cv::Mat(K), float(p.max_dist_diff_m),
                                               float(p.angle_threshold_deg * CV_PI / 180.0), float(p.sigma_depth_m),
                                               float(p.sigma_spatial_px), p.kernel_size, p.iterations);
    }
    cv::Ptr<cv::rgbd::OdometryFrame> current =
        cv::rgbd::OdometryFrame::create(no_image, headDepthMetres(frame.depth_mm));
    gt.push_back(frame.camera_from_head_gt);
    const auto t0 = Clock::now();
    const double c0 = cpuMs();
    icp->prepareFrameCache(current, cv::rgbd::OdometryFrame::CACHE_ALL);
    if (!previous) {
      est.push_back(frame.camera_from_head_gt);  // the chain starts at the true pose
    } else {
      cv::Mat Rt;
      const bool ok = icp->compute(previous, current, Rt);
      fig.ms.push_back(msSince(t0));
      fig.cpu_ms.push_back(cpuMs() - c0);
      // Rt maps the previous frame's points onto the current one's, p_cur = Rt p_prev (as
      // checked against the truth): with the camera fixed that is the head's motion in the
      // camera frame, camera_from_head[i] = Rt * camera_from_head[i-1].
      if (ok) est.push_back(toIsometry(Rt) * est.back());
      else { ++fig.failed; est.push_back(est.back()); }
    }
    previous = current;
    ++fig.frames;
  }
  if (fig.frames < 3) throw std::runtime_error(bag.path + ": too few frames for odometry");

  const std::vector<Eigen::Vector3d> skin = frontSkinPoints(*truth.model, truth.scanned, 3000);
  fig.skin_points = skin.size();
  fig.tum = accuracy(est, gt, alignHeadFrames(est, gt), skin);
  fig.by_poses = accuracy(est, gt, alignHeadFramesByPoses(est, gt), skin);
  fig.from_truth = accuracy(est, gt, Eigen::Isometry3d::Identity(), skin);
  fig.position_spread_mm = positionSpreadMm(est);
  std::vector<double> centre;
  for (std::size_t i = 0; i < est.size(); ++i)
    centre.push_back(1000.0 * (est[i].translation() - gt[i].translation()).norm());
  fig.head_centre_rmse_mm = rmsOf(centre);
  const Eigen::Isometry3d drift = gt.back().inverse() * est.back();
  fig.final_drift_mm = 1000.0 * drift.translation().norm();
  fig.final_drift_deg = Eigen::AngleAxisd(drift.linear()).angle() * 180.0 / M_PI;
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
    << ", \"threads\": " << f.threads
    << ", \"frames\": " << f.frames << ", \"timed_frames\": " << f.total_ms.size()
    << ", \"integrate_ms_median\": " << medianOf(f.integrate_ms) << ", \"raycast_ms_median\": " << medianOf(f.raycast_ms)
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
  s << "{\"bag\": \"" << f.bag << "\", \"head\": \"" << f.head << "\", \"frames\": " << f.frames
    << ", \"failed\": " << f.failed << ", \"ms_median\": " << medianOf(f.ms) << ", \"cpu_ms_median\": " << medianOf(f.cpu_ms) << ", \"ate_rmse_mm\": " << f.tum.ate_rmse_mm
    << ", \"rot_rmse_deg\": " << f.tum.rot_rmse_deg << ", \"overlay_rms_mm\": " << f.tum.overlay_rms_mm
    << ", \"overlay_max_mm\": " << f.tum.overlay_max_mm << ",\n      \"aligned_by_poses\": " << json(f.by_poses)
    << ",\n      \"unaligned_from_true_start\": " << json(f.from_truth) << ",\n      \"position_spread_mm\": ["
    << f.position_spread_mm(0) << ", " << f.position_spread_mm(1) << ", " << f.position_spread_mm(2)
    << "], \"head_centre_rmse_mm\": " << f.head_centre_rmse_mm << ", \"final_drift_mm\": " << f.final_drift_mm
    << ", \"final_drift_deg\": " << f.final_drift_deg << ", \"skin_points\": " << f.skin_points << "}";
  return s.str();
}

void printIcpRow(const IcpFigures& f, const char* note) {
  std::printf("%-28s %6d %6d %7.2f", f.bag.c_str(), f.frames, f.failed, medianOf(f.ms));
  for (const Accuracy* a : {&f.tum, &f.by_poses, &f.from_truth})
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
  int o3d_frames = 60, warmup = 5, icp_frames = 0, icp_scan_frames = 60;
  IcpParams icp_params;
  std::vector<std::string> bags;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc) out = argv[++i];
    else if (a == "--data" && i + 1 < argc) data = argv[++i];
    else if (a == "--o3d-frames" && i + 1 < argc) o3d_frames = std::stoi(argv[++i]);
    else if (a == "--icp-frames" && i + 1 < argc) icp_frames = std::stoi(argv[++i]);
    else if (a == "--icp-scan-frames" && i + 1 < argc) icp_scan_frames = std::stoi(argv[++i]);
    else if (a == "--icp-max-dist-mm" && i + 1 < argc) icp_params.max_dist_diff_m = std::stod(argv[++i]) / 1000.0;
    else if (a == "--icp-angle-deg" && i + 1 < argc) icp_params.angle_threshold_deg = std::stod(argv[++i]);
    else if (a == "--icp-iterations" && i + 1 < argc) {  // fine,middle,coarse
      icp_params.iterations.clear();
      std::istringstream list(argv[++i]);
      for (std::string n; std::getline(list, n, ',');) icp_params.iterations.push_back(std::stoi(n));
      if (icp_params.iterations.size() != 3) { bags.clear(); break; }
    }
    else if (a == "--warmup" && i + 1 < argc) warmup = std::stoi(argv[++i]);
    else if (!a.empty() && a[0] == '-') { bags.clear(); break; }
    else bags.push_back(a);
  }
  if (bags.empty() || o3d_frames <= warmup) {
    std::cerr << "usage: bench_tracking_peers [--data DIR] [--out JSON] [--o3d-frames N (60)] [--warmup N (5)]\n"
                 "                            [--icp-frames N (0 = all)] [--icp-scan-frames N (60, 0 = none)]\n"
                 "                            [--icp-max-dist-mm D (10)] [--icp-angle-deg A (20)]\n"
                 "                            [--icp-iterations FINE,MID,COARSE (10,5,4)] SCAN_OR_LIVE_BAG...\n";
    return 2;
  }
  try {
    open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Warning);
    const double load_start = loadAverage();  // timings are only as good as the machine is quiet
    std::vector<Open3dFigures> o3d[2];  // block resolution 8, 16
    std::vector<Open3dFigures> o3d_one_thread;  // block resolution 8 on one OpenMP thread
    std::vector<IcpFigures> icp, icp_scan;
    for (const std::string& path : bags) {
      const BagInfo bag = bagInfo(path);
      if (bag.script == "scan") {
        const DepthFrames frames = readDepthFrames(path, o3d_frames);
        for (int r = 0; r < 2; ++r) o3d[r].push_back(runOpen3d(bag, frames, r ? 16 : 8, warmup));
        // One thread as well: OpenMP's spinning threads are slowed down many times over when
        // other work shares the cores, a single thread is not (details only).
        const int threads = omp_get_max_threads();
        omp_set_num_threads(1);
        o3d_one_thread.push_back(runOpen3d(bag, frames, 8, warmup));
        omp_set_num_threads(threads);
        // The setting of the earlier measurement: FastICPOdometry on the first frames of a scan.
        if (icp_scan_frames > 0) icp_scan.push_back(runFastIcp(bag, loadTrueHead(data, bag.head), icp_params, icp_scan_frames));
      } else if (bag.script == "live") {
        icp.push_back(runFastIcp(bag, loadTrueHead(data, bag.head), icp_params, icp_frames));
      } else {
        std::cerr << "bench_tracking_peers: skipping " << path << " (script " << bag.script << ", not scan or live)\n";
      }
    }

    std::printf("\nOpen3D 0.16 VoxelBlockGrid on CPU:0, voxel %.3f mm, truncation %.0f voxels, first %d frames (%d warm-up)\n",
                kVoxelM * 1000, kTruncVoxels, o3d_frames, warmup);
    std::printf("%-34s %6s %7s %11s %11s %11s %8s %9s %9s\n", "recording", "block", "threads", "integr. ms",
                "raycast ms", "sum ms", "blocks", "hit share", "|dz| mm");
    for (const auto* figs : {&o3d[0], &o3d[1], &o3d_one_thread})
      for (const auto& f : *figs)
        std::printf("%-34s %6d %7d %11.2f %11.2f %11.2f %8zu %9.3f %9.3f%s\n", f.bag.c_str(), f.block_resolution,
                    f.threads, medianOf(f.integrate_ms), medianOf(f.raycast_ms), medianOf(f.total_ms), f.blocks,
                    f.raycast_valid_share, f.raycast_depth_diff_mm, figs == &o3d_one_thread ? "  (not in the summary)" : "");
    int best = 0;
    if (!o3d[0].empty() && medianOf(pooled(o3d[1], &Open3dFigures::total_ms)) < medianOf(pooled(o3d[0], &Open3dFigures::total_ms)))
      best = 1;

    std::printf("\nOpenCV FastICPOdometry (frame to frame, iterations {%d,%d,%d} fine to coarse, %.0f mm, %.0f deg), "
                "depth cut at %.1f m\n", icp_params.iterations[0], icp_params.iterations[1], icp_params.iterations[2],
                icp_params.max_dist_diff_m * 1000, icp_params.angle_threshold_deg, kDepthMaxM);
    std::printf("%-28s %6s %6s %7s | %-24s | %-24s | %-24s | %9s %13s\n", "recording", "frames", "failed", "ms",
                "TUM-aligned ATE rot ovl", "pose-aligned ATE rot ovl", "from truth ATE rot ovl", "centre mm",
                "spread mm");
    double worst_ate = 0, worst_rot = 0, worst_overlay = 0;
    std::vector<double> icp_ms;
    for (const auto& f : icp_scan) printIcpRow(f, "  (scan start, not in the summary)");
    for (const auto& f : icp) {
      printIcpRow(f, "");
      worst_ate = std::max(worst_ate, f.tum.ate_rmse_mm);
      worst_rot = std::max(worst_rot, f.tum.rot_rmse_deg);
      worst_overlay = std::max(worst_overlay, f.tum.overlay_rms_mm);
      icp_ms.insert(icp_ms.end(), f.ms.begin(), f.ms.end());
    }

    std::ofstream js(out);
    if (!js) throw std::runtime_error("cannot write " + out);
    auto number = [](double v) { return std::isfinite(v) ? std::to_string(v) : std::string("null"); };
    js << "{\n  \"summary\": {\n";
    if (!o3d[0].empty())
      js << "    \"open3d_integrate_ms_median\": " << number(medianOf(pooled(o3d[best], &Open3dFigures::integrate_ms)))
         << ",\n    \"open3d_raycast_ms_median\": " << number(medianOf(pooled(o3d[best], &Open3dFigures::raycast_ms)))
         << ",\n    \"open3d_integrate_raycast_ms_median\": "
         << number(medianOf(pooled(o3d[best], &Open3dFigures::total_ms)))
         << ",\n    \"open3d_block_resolution\": " << (best ? 16 : 8) << (icp.empty() ? "\n" : ",\n");
    if (!icp.empty())
      js << "    \"opencv_fasticp_ms_median\": " << number(medianOf(icp_ms)) << ",\n    \"opencv_fasticp_ate_rmse_mm\": "
         << worst_ate << ",\n    \"opencv_fasticp_rot_rmse_deg\": " << worst_rot
         << ",\n    \"opencv_fasticp_overlay_rms_mm\": " << worst_overlay << "\n";
    js << "  },\n  \"settings\": {\"voxel_size_m\": " << kVoxelM << ", \"trunc_voxel_multiplier\": " << kTruncVoxels
       << ", \"depth_max_m\": " << kDepthMaxM << ", \"depth_scale\": " << kDepthScale << ", \"open3d_frames\": " << o3d_frames
       << ", \"open3d_warmup_frames\": " << warmup
       << ", \"fasticp\": {\"max_dist_diff_m\": " << icp_params.max_dist_diff_m
       << ", \"angle_threshold_deg\": " << icp_params.angle_threshold_deg << ", \"sigma_depth_m\": " << icp_params.sigma_depth_m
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
    for (const auto& f : icp) items.push_back(json(f));
    js << "  \"opencv_fasticp\": " << jsonList(items, "    ") << ",\n";
    items.clear();
    for (const auto& f : icp_scan) items.push_back(json(f));
    js << "  \"opencv_fasticp_scan_start\": " << jsonList(items, "    ") << "\n}\n";
    std::printf("\nload average (1 min) at start and end: %.2f %.2f\nwrote %s\n", load_start, loadAverage(), out.c_str());
  } catch (const std::exception& e) {
    std::cerr << "bench_tracking_peers: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
