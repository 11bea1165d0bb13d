// Tracking benchmark (issue 3, scored as issue 14 asks): for each head, reconstruct on
// `scan`, finish, save the model, then track `live`, `fast` (with and without recovery),
// `occlusion` and `leave` from the saved model, as a restarted node would. Every script is
// scored with the one alignment of the model frame to the true head frame fitted on the scan
// (summary `alignment`: "scan"); frames the tracker declares lost are counted (tracked ratio)
// and left out of the errors. Per-stage times and the whole per-frame path (face detection and
// segmentation included), ATE and rotation RMSE against the ground truth, the overlay error on
// the true skin, the model's surface error against the true iso-surface, the fraction of
// frames within 3 mm and the frames needed to relocalize. OpenCV's FastICPOdometry is timed
// beside ours on each `live` frame (FastIcpTimer): the summary's times of it are those. The
// peers' summary (bench_tracking_peers, same frames: their accuracy, and their times from that
// process as *_separate_process) and the start under every environment (bench_tracking_start)
// are merged in.
//
// Usage: bench_tracking --data ../shared/data --bags bags --out build/bench/tracking.json
//                       [--peers build/bench/tracking_peers.json] [--heads headsq,chris_t1]
//                       [--start build/bench/tracking_start.json]
//                       [--verbose-frames n]   per-frame reports and motion against the truth
//                                              (n < 0: the reports of untracked frames)
//                       [--scripts occlusion,leave]  only these after the scan: their figures, no JSON
//        bench_tracking --scan-only HEAD [--bags bags]   reconstruction stages only (A/B timing),
//                                              writes no JSON
//                       [--depth-pattern FILE]  the sensor's fixed depth error taken off
//                                              every raw depth image (calibrate_depth_pattern)
//        bench_tracking --icp-check BAG        diagnostics: ICP from the previous true pose
//                                              against a model fused with the true poses
#include "marvis_render/volume_io.hpp"
#include "marvis_sim/bag_frames.hpp"
#include "marvis_sim/head_model.hpp"
#include "marvis_sim/recording.hpp"
#include "marvis_sim/trajectory_metrics.hpp"
#include "marvis_tracking/face_segmentation.hpp"
#include "marvis_tracking/kinfu_tracker.hpp"

#include "fast_icp_peer.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <memory>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

using namespace marvis_tracking;
using marvis_sim::Poses;

namespace {

int g_verbose_frames = 0;  // print the first n frames' reports of each sequence
// The sensor's fixed depth error (--depth-pattern, calibrate_depth_pattern), taken off every
// raw depth image as the graph's Rectify nodelet does; empty: none.
marvis_tracking::DepthPattern g_depth_pattern;
std::string g_scripts;     // --scripts a,b: only these after the scan (A/B runs; JSON only with --out)
// The stages timed while reconstructing on `scan` (medians reported per stage).
constexpr const char* kScanStages[] = {"detect", "filter", "maps", "icp", "integrate", "raycast", "reconstruction"};

struct Sequence {
  std::string name;
  Poses est, gt;
  std::vector<bool> tracked;
  int recovered = 0, relocalized = 0, lost_frames = 0, faces_found = 0;
  std::vector<double> icp_iterations;  // per frame, all pyramid levels
  std::map<std::string, std::vector<double>> ms;  // per stage, per frame
};

double median(std::vector<double> v) { return marvis_sim::medianOf(std::move(v)); }

// OpenCV's FastICPOdometry, with OpenCV's defaults and with our gates, timed on each frame of
// `live` beside ours in this process, alternating which goes first: the time to compare ours
// with, free of a host whose speed changes between runs. It is given the head as
// bench_tracking_peers gives it (its HeadFrames: the head box and depth band, found untimed by a
// segmenter of its own) and timed as there: the frame's pyramids built once, then the ICP
// against the previous frame. Its accuracy is bench_tracking_peers' to score.
struct FastIcpTimer {
  std::array<marvis_sim::FastIcpParams, 2> params{marvis_sim::openCvDefaultFastIcpParams(),
                                                  marvis_sim::FastIcpParams{}};
  std::array<cv::Ptr<cv::rgbd::FastICPOdometry>, 2> icp;
  std::array<cv::Ptr<cv::rgbd::OdometryFrame>, 2> previous;
  std::array<std::vector<double>, 2> ms;  // per frame after the first: defaults, ours
  FaceSegmenter head;
  bool focal_set = false;

  void step(const marvis_sim::RgbdFrame& f) {
    if (!focal_set) head.setFocalLength(float(f.fx)), focal_set = true;
    const cv::Mat depth_m =
        marvis_sim::depthMetresWithin(marvis_sim::headOnlyDepthMm(head, f.rgb, f.depth_mm), marvis_sim::kPeerDepthMaxM);
    for (std::size_t k = 0; k < icp.size(); ++k) {
      if (!icp[k]) icp[k] = marvis_sim::makeFastIcp(params[k], cv::Matx33d(f.fx, 0, f.cx, 0, f.fy, f.cy, 0, 0, 1));
      cv::Ptr<cv::rgbd::OdometryFrame> current = cv::rgbd::OdometryFrame::create(cv::Mat(), depth_m.clone());
      const auto t0 = std::chrono::steady_clock::now();
      icp[k]->prepareFrameCache(current, cv::rgbd::OdometryFrame::CACHE_ALL);
      if (previous[k]) {
        cv::Mat Rt;
        icp[k]->compute(previous[k], current, Rt);
        ms[k].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      }
      previous[k] = current;
    }
  }
};

Sequence run(KinfuTracker& tracker, FaceSegmenter& segmenter, const std::string& bag, const std::string& name,
             FastIcpTimer* fasticp = nullptr, int max_frames = 0) {
  Sequence s;
  s.name = name;
  marvis_sim::BagFrameReader reader(bag, {}, true, g_depth_pattern);
  marvis_sim::RgbdFrame f;
  segmenter.reset();
  int n = 0;
  while (reader.next(f) && (max_frames <= 0 || n < max_frames)) {
    ++n;
    const bool reconstructing = !tracker.frozen();
    // The head alone while the model is built and while it is lost (relocalisation must not
    // see the body), as face_segmentation restricts it.
    const bool restrict = reconstructing || tracker.state() == marvis_tracking::TrackingState::Lost;
    // The whole per-frame path as the nodelets run it: face detection and segmentation,
    // then filtering, maps, ICP, the model view (and fusion while reconstructing).
    const bool time_peer = fasticp && !reconstructing;
    if (time_peer && n % 2) fasticp->step(f);  // the peer first on odd frames, ours first on even
    const auto path_start = std::chrono::steady_clock::now();
    // While tracking, only the depth around the head the last frame was tracked at.
    const SegmentedDepth seg = segmenter.process(f.rgb, f.depth_mm, restrict, false, true, tracker.trackedHeadRoi());
    // The camera's whole depth too, to judge the frozen model's fit by (as the nodelet has it).
    const cv::Mat camera_m = reconstructing ? cv::Mat() : marvis_tracking::depthToMetres(f.depth_mm);
    const FrameReport r = tracker.process(seg.depth_m, seg.raw_m, camera_m);
    const double path_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - path_start).count();
    if (time_peer && n % 2 == 0) fasticp->step(f);
    s.est.push_back(tracker.pose().cast<double>());
    s.gt.push_back(f.camera_from_head_gt);
    s.tracked.push_back(r.tracked);
    if (n <= g_verbose_frames && s.est.size() >= 2) {
      // Frame-to-frame motion of the head in the camera frame: estimate against truth.
      const std::size_t k = s.est.size() - 1;
      const Eigen::Isometry3d de = s.est[k] * s.est[k - 1].inverse(), dg = s.gt[k] * s.gt[k - 1].inverse();
      const Eigen::Vector3d c = s.gt[k - 1].translation();
      std::cout << "    motion est " << Eigen::AngleAxisd(de.linear()).angle() * 180 / M_PI << " deg "
                << ((de * c) - c).norm() * 1000 << " mm, truth " << Eigen::AngleAxisd(dg.linear()).angle() * 180 / M_PI
                << " deg " << ((dg * c) - c).norm() * 1000 << " mm\n";
    }
    if (n <= g_verbose_frames || (g_verbose_frames < 0 && !r.tracked))
      std::cout << "    " << name << " " << n << " " << toString(r.state) << (r.tracked ? " tracked" : " LOST")
                << " rms " << r.icp.rms * 1000 << " mm inliers " << r.icp.inliers << "/" << r.icp.live_points << " eig "
                << r.icp.min_eigenvalue << " face " << seg.face_detected << " box "
                << (seg.face ? std::to_string(seg.face->x) + "," + std::to_string(seg.face->y) + " " +
                                   std::to_string(seg.face->width)
                             : "-")
                << " kept " << cv::countNonZero(seg.depth_m) << " support " << r.model_support << " visible "
                << r.visible_model_share << " " << r.message << "\n";
    s.recovered += r.recovered;
    s.relocalized += r.relocalized;
    s.lost_frames += !r.tracked;
    s.faces_found += seg.face_detected;
    s.icp_iterations.push_back(r.icp.iterations);
    s.ms["detect"].push_back(seg.detect_ms);
    s.ms["filter"].push_back(seg.filter_ms);
    s.ms["maps"].push_back(r.times.maps_ms);
    s.ms["icp"].push_back(r.times.icp_ms);
    s.ms["integrate"].push_back(r.times.integrate_ms);
    s.ms["raycast"].push_back(r.times.raycast_ms);
    s.ms["recovery"].push_back(r.times.recovery_ms);
    const double tracking = seg.filter_ms + r.times.maps_ms + r.times.icp_ms + r.times.raycast_ms + r.times.recovery_ms;
    s.ms[reconstructing ? "reconstruction" : "live"].push_back(tracking + seg.detect_ms + r.times.integrate_ms);
    if (!reconstructing) s.ms["live_tracking"].push_back(tracking);
    if (!reconstructing) s.ms["live_path"].push_back(path_ms);
    if (r.integrated) s.ms["integrate_raycast"].push_back(r.times.integrate_ms + r.times.raycast_ms);
  }
  std::cout << "  " << name << ": " << n << " frames, " << s.lost_frames << " untracked, " << s.recovered
            << " recovered, " << s.relocalized << " relocalized, face found in " << s.faces_found << ", ICP iterations median "
            << (s.icp_iterations.empty() ? 0.0 : median(s.icp_iterations)) << "\n";
  return s;
}

// First frame at which the head is wholly back in view after having been mostly out of it,
// by the ground truth: every front skin point projects into the image.
int headBackFrame(const Sequence& s, const std::vector<Eigen::Vector3d>& skin, const PinholeCameraf& K) {
  bool was_out = false;
  for (std::size_t i = 0; i < s.gt.size(); ++i) {
    int inside = 0;
    for (const auto& p : skin) {
      const Eigen::Vector3d c = s.gt[i] * p;
      const double u = K.fx * c.x() / c.z() + K.cx, v = K.fy * c.y() / c.z() + K.cy;
      inside += c.z() > 0 && u >= 0 && v >= 0 && u < K.width && v < K.height;
    }
    if (inside < int(skin.size()) / 2) was_out = true;
    if (was_out && inside == int(skin.size())) return int(i);
  }
  return -1;
}

std::string jsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream o;
  o << std::setprecision(6) << v;
  return o.str();
}

struct HeadResult {
  std::string head;
  std::map<std::string, double> figures;
  std::array<std::vector<double>, 2> fasticp_ms;  // FastIcpTimer's, on `live`
};

HeadResult benchHead(const std::string& head_name, const std::string& data, const std::string& bags,
                     const std::string& out_dir) {
  HeadResult result;
  result.head = head_name;
  auto& F = result.figures;
  const marvis_sim::HeadPreset* preset = marvis_sim::findHeadPreset(head_name);
  if (!preset) throw std::runtime_error("unknown head " + head_name);
  const marvis_render::Volume scanned = marvis_render::readVolume(data + "/volumes/" + preset->file);
  const marvis_sim::HeadModel head(scanned, preset->iso, preset->anatomy);
  const std::vector<Eigen::Vector3d> skin = marvis_sim::frontSkinPoints(head, scanned, 3000);
  std::cout << head_name << ": " << skin.size() << " front skin points\n";

  marvis_sim::BagFrameReader probe(bags + "/" + head_name + "_scan.bag", {}, true, g_depth_pattern);
  marvis_sim::RgbdFrame first;
  if (!probe.next(first)) throw std::runtime_error("empty scan recording for " + head_name);
  const PinholeCameraf K = marvis_sim::intrinsicsOf(first);

  // --- reconstruction on `scan`
  KinfuParams params;
  FaceSegmenter segmenter;
  KinfuTracker tracker(params, K);
  const Sequence scan = run(tracker, segmenter, bags + "/" + head_name + "_scan.bag", "scan");
  std::string why;
  const auto t0 = std::chrono::steady_clock::now();
  if (!tracker.finishReconstruction(&why)) throw std::runtime_error("reconstruction failed: " + why);
  F["finish_ms"] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const std::string model = out_dir + "/" + head_name + "_model";
  tracker.saveModel(model);
  const Eigen::Isometry3d scan_offset = marvis_sim::alignHeadFrames(scan.est, scan.gt, scan.tracked);
  F["scan_ate_rmse_mm"] = marvis_sim::ateRmseMm(scan.est, scan.gt, scan_offset, scan.tracked);
  F["scan_rot_rmse_deg"] = marvis_sim::rotationRmseDeg(scan.est, scan.gt, scan_offset, scan.tracked);
  F["scan_untracked_frames"] = scan.lost_frames;
  for (const char* stage : kScanStages) F[std::string("scan_") + stage + "_ms_median"] = median(scan.ms.at(stage));
  const auto& ir = scan.ms.at("integrate_raycast");
  F["integrate_raycast_ms_median"] = median(ir);
  F["integrate_raycast_ms_median_first60"] =
      median(std::vector<double>(ir.begin(), ir.begin() + std::min<std::size_t>(60, ir.size())));
  F["model_blocks"] = double(tracker.volume().allocatedBlocks());
  F["model_memory_mb"] = tracker.volume().memoryBytes() / 1e6;

  // Model surface against the true iso-surface, in the true head frame.
  const TriangleMesh& mesh = tracker.mesh();
  std::vector<Eigen::Vector3d> points, normals;
  for (std::size_t i = 0; i < mesh.vertices.size(); i += 7) {
    if (mesh.normals[i].squaredNorm() < 0.5f) continue;
    points.push_back(scan_offset * mesh.vertices[i].cast<double>());
    normals.push_back(scan_offset.linear() * mesh.normals[i].cast<double>());
  }
  const marvis_sim::SurfaceError surface = marvis_sim::surfaceErrorMm(head, points, normals);
  F["model_rms_mm"] = surface.rms_mm;
  F["model_median_mm"] = surface.median_mm;
  F["model_vertices"] = double(mesh.vertices.size());
  F["model_points_missed_ratio"] = double(surface.missed) / std::max<std::size_t>(1, surface.missed + surface.measured);

  // --- the other scripts, from the saved model, as a restarted node would
  auto fromModel = [&](bool recovery) {
    KinfuParams p = params;
    p.recovery = recovery;
    auto t = std::make_unique<KinfuTracker>(p, K);
    t->loadModel(model);  // starts LOST: the head-pose estimator finds the head
    return t;
  };
  std::map<std::string, Sequence> seqs;
  FastIcpTimer fasticp;
  for (const char* script : {"live", "fast", "occlusion", "leave"}) {
    if (!g_scripts.empty() && g_scripts.find(script) == std::string::npos) continue;
    auto t = fromModel(true);
    const bool live = std::string(script) == "live";
    seqs[script] =
        run(*t, segmenter, bags + "/" + head_name + "_" + script + ".bag", script, live ? &fasticp : nullptr);
  }
  result.fasticp_ms = fasticp.ms;
  if (!fasticp.ms[0].empty()) {
    F["live_fasticp_default_ms_median_interleaved"] = median(fasticp.ms[0]);
    F["live_fasticp_ms_median_interleaved"] = median(fasticp.ms[1]);
  }
  if (seqs.count("fast")) {
    // Without recovery the first frame still needs a pose: the one relocalized above.
    auto t = fromModel(false);
    t->setPoseGuess(seqs["fast"].est.front().cast<float>());
    seqs["fast_no_recovery"] = run(*t, segmenter, bags + "/" + head_name + "_fast.bag", "fast_no_recovery");
  }
  // One alignment for every script. The model frame is fixed when reconstruction starts, so
  // the offset fitted on the scan serves every later recording; a fit on each sequence would
  // absorb a constant bias and is reported beside it only as a diagnostic (*_self_aligned).
  // Frames the tracker declared lost are left out of the errors and counted in the ratios.
  const Eigen::Isometry3d& offset = scan_offset;
  // Diagnostic: the same one alignment, fitted on the scan at the head instead of at its camera
  // positions, whose 0.75 m lever turns each frame's rotation error into millimetres at the
  // head (alignHeadFramesAtHead; *_scan_head_fit; the summary keeps the position fit).
  const Eigen::Isometry3d scan_head_offset = marvis_sim::alignHeadFramesAtHead(scan.est, scan.gt, scan.tracked);
  std::map<std::string, std::vector<bool>> within3mm;  // per script and frame
  for (const auto& [name, s] : seqs) {
    const std::vector<double> overlay = marvis_sim::overlayErrorsMm(s.est, s.gt, offset, skin, s.tracked);
    std::vector<bool>& good = within3mm[name];
    for (std::size_t i = 0; i < overlay.size(); ++i) {
      good.push_back(s.tracked[i] && overlay[i] <= 3.0);
      if (g_verbose_frames < 0 && s.tracked[i] && overlay[i] > 3.0)  // tracked, but off
        std::cout << "    " << name << " " << i + 1 << " tracked " << overlay[i] << " mm off\n";
    }
    F[name + "_tracked_ratio"] = 1.0 - double(s.lost_frames) / s.tracked.size();
    F[name + "_tracked_3mm_ratio"] = double(std::count(good.begin(), good.end(), true)) / good.size();
    F[name + "_ate_rmse_mm"] = marvis_sim::ateRmseMm(s.est, s.gt, offset, s.tracked);
    F[name + "_rot_rmse_deg"] = marvis_sim::rotationRmseDeg(s.est, s.gt, offset, s.tracked);
    F[name + "_overlay_rms_mm"] = marvis_sim::rmsOf(overlay);
    const std::vector<double> at_head = marvis_sim::overlayErrorsMm(s.est, s.gt, scan_head_offset, skin, s.tracked);
    F[name + "_overlay_rms_mm_scan_head_fit"] = marvis_sim::rmsOf(at_head);
    F[name + "_tracked_3mm_ratio_scan_head_fit"] =
        double(std::count_if(at_head.begin(), at_head.end(), [](double e) { return e <= 3.0; })) / at_head.size();
    if (s.lost_frames + 3 <= int(s.tracked.size())) {
      const Eigen::Isometry3d self = marvis_sim::alignHeadFrames(s.est, s.gt, s.tracked);
      F[name + "_ate_rmse_mm_self_aligned"] = marvis_sim::ateRmseMm(s.est, s.gt, self, s.tracked);
      F[name + "_overlay_rms_mm_self_aligned"] =
          marvis_sim::rmsOf(marvis_sim::overlayErrorsMm(s.est, s.gt, self, skin, s.tracked));
    }
    F[name + "_recovered"] = s.recovered;
    F[name + "_relocalized"] = s.relocalized;
    if (!s.ms.at("recovery").empty()) {
      std::vector<double> rec;
      for (double v : s.ms.at("recovery"))
        if (v > 0) rec.push_back(v);
      F[name + "_recovery_ms_median"] = rec.empty() ? NAN : median(rec);
    }
  }
  if (!g_scripts.empty()) {  // A/B runs of some scripts: their figures only
    for (const auto& [name, s] : seqs)
      std::cout << "  " << head_name << " " << name << ": tracked " << F[name + "_tracked_ratio"] << ", within 3 mm "
                << F[name + "_tracked_3mm_ratio"] << ", overlay RMS " << F[name + "_overlay_rms_mm"] << " mm\n";
    if (const auto live = seqs.find("live"); live != seqs.end()) {  // where a speed-up shows
      std::cout << "  " << head_name << " live, median ms:";
      for (const char* stage : {"detect", "filter", "maps", "icp", "raycast", "live_tracking", "live_path"})
        std::cout << " " << stage << " " << median(live->second.ms.at(stage));
      if (!fasticp.ms[0].empty())
        std::cout << "; FastICPOdometry beside it " << median(fasticp.ms[0]) << " (OpenCV's defaults), "
                  << median(fasticp.ms[1]) << " (ours)";
      std::cout << "\n";
    }
    return result;
  }
  const Sequence& live = seqs["live"];
  for (const char* stage : {"detect", "filter", "maps", "icp", "raycast", "recovery", "live_tracking", "live_path"})
    F[std::string("live_") + stage + "_ms_median"] = median(live.ms.at(stage));
  const Sequence& leave = seqs["leave"];
  const int back = headBackFrame(leave, skin, K);
  const std::vector<bool>& good = within3mm.at("leave");
  int relocalized_at = -1;
  for (int i = std::max(0, back); back >= 0 && i < int(good.size()); ++i)
    if (good[std::size_t(i)]) {
      relocalized_at = i;
      break;
    }
  F["leave_head_back_frame"] = back;
  F["leave_relocalize_frames"] = back >= 0 && relocalized_at >= 0 ? relocalized_at - back : NAN;
  for (const auto& [k, v] : F) std::cout << "  " << head_name << " " << k << " = " << v << "\n";
  return result;
}

// Diagnostics: the model fused with the true poses, ICP from the previous true pose.
void icpCheck(const std::string& bag, int frames) {
  marvis_sim::BagFrameReader reader(bag, {}, true, g_depth_pattern);
  marvis_sim::RgbdFrame f;
  FaceSegmenter seg;
  std::unique_ptr<TsdfVolume> volume;
  Eigen::Isometry3f prev;
  PinholeCameraf K;
  for (int n = 0; n < frames && reader.next(f); ++n) {
    K = marvis_sim::intrinsicsOf(f);
    const SegmentedDepth s = seg.process(f.rgb, f.depth_mm, true);
    const Eigen::Isometry3f gt = f.camera_from_head_gt.cast<float>();
    if (!volume) {
      volume = std::make_unique<TsdfVolume>();
    } else {
      const ModelView ref = volume->rayCast(K, prev);
      const LiveFrame live = makeLiveFrame(s.depth_m, K);
      const IcpResult r = alignToModel(live, ref, K, prev, prev);
      const Eigen::Isometry3f err = r.camera_from_model * gt.inverse();
      std::cout << "icp " << n << " ok " << r.ok << " rms " << r.rms * 1000 << " err "
                << err.translation().norm() * 1000 << " mm (at the head origin "
                << ((err * gt.translation()) - gt.translation()).norm() * 1000 << ") "
                << Eigen::AngleAxisf(err.linear()).angle() * 180 / M_PI << " deg; ref px "
                << cv::countNonZero(ref.depth) << " live " << live.validFinest() << "\n";
    }
    volume->integrate(s.raw_m, K, gt);
    prev = gt;
  }
}

double worst(const std::vector<HeadResult>& heads, const std::string& key, bool max) {
  double w = max ? -INFINITY : INFINITY;
  for (const auto& h : heads) {
    const auto it = h.figures.find(key);
    const double v = it == h.figures.end() ? NAN : it->second;
    if (!std::isfinite(v)) return NAN;  // a head without the figure fails the goal
    w = max ? std::max(w, v) : std::min(w, v);
  }
  return w;
}

// A flat JSON object's members as key -> the value's JSON text (a number, a quoted string or
// null), as bench_tracking_peers and bench_tracking_start write their summaries.
std::vector<std::pair<std::string, std::string>> readSummary(const std::string& path) {
  std::vector<std::pair<std::string, std::string>> out;
  std::ifstream in(path);
  if (!in) {
    std::cerr << "bench_tracking: no " << path << ": its figures are left out of the summary\n";
    return out;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  const std::size_t start = text.find("\"summary\"");
  if (start == std::string::npos) return out;
  const std::size_t open = text.find('{', start), close = text.find('}', open);
  std::istringstream items(text.substr(open + 1, close - open - 1));
  for (std::string item; std::getline(items, item, ',');) {
    const std::size_t q1 = item.find('"'), q2 = item.find('"', q1 + 1), colon = item.find(':', q2);
    if (q1 == std::string::npos || q2 == std::string::npos || colon == std::string::npos) continue;
    std::string value = item.substr(colon + 1);
    value.erase(0, value.find_first_not_of(" \n\t"));
    value.erase(value.find_last_not_of(" \n\t") + 1);
    out.emplace_back(item.substr(q1 + 1, q2 - q1 - 1), value);
  }
  return out;
}

std::string jsonText(const std::string& s) { return "\"" + s + "\""; }

}  // namespace

// Reconstruction on `scan` alone: stage medians and the summary's integrate + ray cast figure.
int scanOnly(const std::string& head_name, const std::string& bags) {
  const std::string bag = bags + "/" + head_name + "_scan.bag";
  marvis_sim::BagFrameReader probe(bag, {}, true, g_depth_pattern);
  marvis_sim::RgbdFrame first;
  if (!probe.next(first)) throw std::runtime_error("empty scan recording " + bag);
  FaceSegmenter segmenter;
  KinfuTracker tracker(KinfuParams{}, marvis_sim::intrinsicsOf(first));
  const Sequence scan = run(tracker, segmenter, bag, "scan");
  for (const char* stage : kScanStages) std::cout << "  " << stage << " " << median(scan.ms.at(stage)) << " ms\n";
  const auto& ir = scan.ms.at("integrate_raycast");
  std::cout << "  integrate_raycast_first60 "
            << median(std::vector<double>(ir.begin(), ir.begin() + std::min<std::size_t>(60, ir.size()))) << " ms\n";
  const Eigen::Isometry3d offset = marvis_sim::alignHeadFrames(scan.est, scan.gt, scan.tracked);
  std::cout << "  scan ATE " << marvis_sim::ateRmseMm(scan.est, scan.gt, offset, scan.tracked) << " mm, blocks "
            << tracker.volume().allocatedBlocks() << "\n";
  return 0;
}

using Summary = std::vector<std::pair<std::string, std::string>>;  // values as JSON text

void writeJson(const std::string& out, const Summary& summary, const std::vector<HeadResult>& heads) {
  std::ofstream json(out);
  if (!json) throw std::runtime_error("cannot write " + out);
  json << "{\n  \"summary\": {";
  for (std::size_t i = 0; i < summary.size(); ++i)
    json << (i ? ",\n" : "\n") << "    \"" << summary[i].first << "\": " << summary[i].second;
  json << "\n  },\n  \"heads\": {";
  for (std::size_t h = 0; h < heads.size(); ++h) {
    json << (h ? ",\n" : "\n") << "    \"" << heads[h].head << "\": {";
    std::size_t i = 0;
    for (const auto& [k, v] : heads[h].figures)
      json << (i++ ? ",\n" : "\n") << "      \"" << k << "\": " << jsonNumber(v);
    json << "\n    }";
  }
  json << "\n  }\n}\n";
}

// The A/B figures of some scripts (--scripts), worst head each, and which recordings they
// were measured on (the sidecar's realism).
Summary scriptSummary(const std::vector<HeadResult>& heads, const std::string& bags) {
  Summary summary;
  const std::string realism = marvis_sim::sidecarValue(bags + "/" + heads.front().head + "_scan.bag", "realism");
  summary.push_back({"recordings", jsonText(realism.empty() ? "clean" : realism)});
  summary.push_back({"alignment", jsonText("scan")});
  summary.push_back({"model_rms_mm_max", jsonNumber(worst(heads, "model_rms_mm", true))});
  summary.push_back({"scan_ate_rmse_mm_max", jsonNumber(worst(heads, "scan_ate_rmse_mm", true))});
  std::stringstream list(g_scripts);
  for (std::string sc; std::getline(list, sc, ',');) {
    for (const char* k : {"_ate_rmse_mm", "_rot_rmse_deg", "_overlay_rms_mm", "_overlay_rms_mm_scan_head_fit"})
      summary.push_back({sc + k + "_max", jsonNumber(worst(heads, sc + k, true))});
    for (const char* k : {"_tracked_ratio", "_tracked_3mm_ratio"})
      summary.push_back({sc + k + "_min", jsonNumber(worst(heads, sc + k, false))});
  }
  return summary;
}

int main(int argc, char** argv) {
  std::string data = "../shared/data", bags = "bags", out = "build/bench/tracking.json",
              peers = "build/bench/tracking_peers.json", start = "build/bench/tracking_start.json",
              heads_arg = "headsq,chris_t1", scan_only;
  bool out_given = false;
  if (argc % 2 == 0) {
    std::cerr << "usage: bench_tracking [--data DIR] [--bags DIR] [--out JSON] [--peers JSON] [--start JSON]\n"
                 "  [--heads a,b] [--scripts live,fast (A/B: these scripts only)] [--verbose-frames N]\n"
                 "  [--scan-only HEAD] [--icp-check BAG] [--depth-pattern FILE]\n";
    return 2;
  }
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--data")
      data = argv[i + 1];
    else if (a == "--bags")
      bags = argv[i + 1];
    else if (a == "--out")
      out = argv[i + 1], out_given = true;
    else if (a == "--peers")
      peers = argv[i + 1];
    else if (a == "--start")
      start = argv[i + 1];
    else if (a == "--heads")
      heads_arg = argv[i + 1];
    else if (a == "--verbose-frames")
      g_verbose_frames = std::stoi(argv[i + 1]);
    else if (a == "--scripts")
      g_scripts = argv[i + 1];
    else if (a == "--icp-check") {
      icpCheck(argv[i + 1], 40);
      return 0;
    } else if (a == "--scan-only")
      scan_only = argv[i + 1];
    else if (a == "--depth-pattern") {
      auto loaded = marvis_tracking::loadDepthPattern(argv[i + 1]);
      if (!loaded) {
        std::cerr << "bench_tracking: " << loaded.error() << "\n";
        return 2;
      }
      g_depth_pattern = loaded.value();
      std::cout << "bench_tracking: depth pattern " << argv[i + 1] << " (" << g_depth_pattern.walls << " walls, "
                << g_depth_pattern.z_min_m << "-" << g_depth_pattern.z_max_m << " m) taken off every depth image\n";
    } else {
      std::cerr << "bench_tracking: unknown option " << a << "\n";
      return 2;
    }
  }
  try {
    if (!scan_only.empty()) return scanOnly(scan_only, bags);
    const std::string out_dir = out.substr(0, out.find_last_of('/'));
    std::vector<HeadResult> heads;
    std::stringstream list(heads_arg);
    for (std::string h; std::getline(list, h, ',');) heads.push_back(benchHead(h, data, bags, out_dir));
    if (!g_scripts.empty()) {
      if (out_given) writeJson(out, scriptSummary(heads, bags), heads);
      return 0;
    }
    const auto peer_summary = readSummary(peers);
    // Integration + ray cast against Open3D's: the figure of ours measured beside Open3D's in
    // one process, interleaved frame by frame (bench_tracking_peers), when there is one.
    std::string integrate_raycast = jsonNumber(worst(heads, "integrate_raycast_ms_median_first60", true));
    for (const auto& [k, v] : peer_summary)
      if (k == "integrate_raycast_ms_median_interleaved") integrate_raycast = v;
    // Values as JSON text: numbers, and the way later scripts are aligned.
    Summary summary = {
        {"alignment", jsonText("scan")},
        {"depth_pattern", jsonText(g_depth_pattern.empty() ? "none" : "removed, calibrated on a wall recording")},
        {"live_ate_rmse_mm_max", jsonNumber(worst(heads, "live_ate_rmse_mm", true))},
        {"live_rot_rmse_deg_max", jsonNumber(worst(heads, "live_rot_rmse_deg", true))},
        {"live_overlay_rms_mm_max", jsonNumber(worst(heads, "live_overlay_rms_mm", true))},
        {"live_tracked_ratio_min", jsonNumber(worst(heads, "live_tracked_ratio", false))},
        {"model_rms_mm_max", jsonNumber(worst(heads, "model_rms_mm", true))},
        {"fast_tracked_ratio_min", jsonNumber(worst(heads, "fast_tracked_3mm_ratio", false))},
        {"fast_tracked_ratio_no_recovery", jsonNumber(worst(heads, "fast_no_recovery_tracked_3mm_ratio", false))},
        {"leave_relocalize_frames_max", jsonNumber(worst(heads, "leave_relocalize_frames", true))},
        {"leave_overlay_rms_mm_max", jsonNumber(worst(heads, "leave_overlay_rms_mm", true))},
        {"occlusion_tracked_ratio_min", jsonNumber(worst(heads, "occlusion_tracked_3mm_ratio", false))},
        {"live_ms_median", jsonNumber(worst(heads, "live_live_tracking_ms_median", true))},
        {"live_ms_with_segmentation_median", jsonNumber(worst(heads, "live_live_path_ms_median", true))},
        {"reconstruction_ms_median", jsonNumber(worst(heads, "scan_reconstruction_ms_median", true))},
        {"integrate_raycast_ms_median", integrate_raycast},
        {"integrate_raycast_ms_median_in_tracker",
         jsonNumber(worst(heads, "integrate_raycast_ms_median_first60", true))},
        // Diagnostics, not goals: the same scan's one alignment fitted at the head.
        {"live_overlay_rms_mm_max_scan_head_fit", jsonNumber(worst(heads, "live_overlay_rms_mm_scan_head_fit", true))},
        {"fast_tracked_ratio_min_scan_head_fit",
         jsonNumber(worst(heads, "fast_tracked_3mm_ratio_scan_head_fit", false))},
    };
    // FastICPOdometry's time as measured here, beside ours on the same frames (both heads'
    // frames pooled, as bench_tracking_peers pools them); the accuracy stays the peers' bench's.
    std::array<std::vector<double>, 2> pooled;
    for (const HeadResult& h : heads)
      for (std::size_t k = 0; k < pooled.size(); ++k)
        pooled[k].insert(pooled[k].end(), h.fasticp_ms[k].begin(), h.fasticp_ms[k].end());
    if (!pooled[0].empty()) {
      summary.push_back({"opencv_fasticp_default_ms_median", jsonNumber(median(pooled[0]))});
      summary.push_back({"opencv_fasticp_ms_median", jsonNumber(median(pooled[1]))});
      summary.push_back({"opencv_fasticp_timing", jsonText("interleaved with ours, same frames, this process")});
    }
    // The peers' figures (same frames, bench_tracking_peers) and the start under every
    // environment (bench_tracking_start), as they wrote them; a time also measured here is
    // kept beside it as the other process's.
    for (const auto& summary_of : {peer_summary, readSummary(start)})
      for (const auto& item : summary_of) {
        const bool here =
            std::any_of(summary.begin(), summary.end(), [&](const auto& s) { return s.first == item.first; });
        if (!here)
          summary.push_back(item);
        else if (item.first.rfind("opencv_fasticp", 0) == 0)
          summary.push_back({item.first + "_separate_process", item.second});
      }
    writeJson(out, summary, heads);
    std::cout << "tracking summary:\n";
    for (const auto& [k, v] : summary) std::cout << "  " << k << " = " << v << "\n";
    std::cout << "wrote " << out << "\n";
  } catch (const std::exception& e) {
    std::cerr << "bench_tracking: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
