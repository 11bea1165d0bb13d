// The tracker's state machine on an analytic head turning slowly: reconstruction, finish,
// tracking with a frozen model, save/load and resuming from a pose guess; bad input.
#include "marvis_tracking/kinfu_tracker.hpp"
#include "synthetic_scene.hpp"

#include <gtest/gtest.h>

#include <sys/stat.h>
#include <opencv2/imgproc.hpp>

#include <cstdio>

using namespace marvis_tracking;
using namespace marvis_tracking::test;

namespace {
Eigen::Isometry3f facingAtYaw(float yaw_deg) {
  Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
  T.linear().col(0) = Eigen::Vector3f(0, 0, -1);
  T.linear().col(1) = Eigen::Vector3f(1, 0, 0);
  T.linear().col(2) = Eigen::Vector3f(0, -1, 0);
  T.translation() = Eigen::Vector3f(0, 0, 0.75f);
  return T * pose(0, 0, yaw_deg, Eigen::Vector3f::Zero());
}
}  // namespace

TEST(KinfuTracker, ReconstructsTracksSavesAndResumes) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  KinfuParams params;
  params.recovery = false;  // the head-pose estimator has its own tests
  KinfuTracker tracker(params, K);
  EXPECT_FALSE(tracker.finishReconstruction());

  Eigen::Isometry3f first_est, first_true;
  for (int k = 0; k < 6; ++k) {
    const Eigen::Isometry3f T = facingAtYaw(0.3f * k);
    const cv::Mat depth = renderDepth(head, K, T);
    const FrameReport r = tracker.process(bilateralFilterDepth(depth), depth);
    ASSERT_TRUE(r.tracked) << k << ": " << r.message;
    EXPECT_EQ(r.state, TrackingState::Reconstructing);
    EXPECT_TRUE(r.integrated);
    if (k == 0) {
      first_est = tracker.pose();
      first_true = T;
    }
    // Motion since the first frame, estimated against true, at the head.
    const Eigen::Isometry3f de = tracker.pose() * first_est.inverse(), dt = T * first_true.inverse();
    const Eigen::Vector3f c = first_true.translation();
    EXPECT_LT(((de * c) - (dt * c)).norm(), 1e-3f) << k;  // loose: the filter biases ICP (see the note in README)
    // 0.1 deg with every pixel fused; the edge margin takes the silhouettes' band off the
    // first views' model (0.11-0.13 deg here on noise-free views, while on the recordings,
    // whose silhouettes the sensor widens, it lowers the scan's error).
    EXPECT_LT(rotationErrorDeg(de, dt), 0.15f) << k;
  }
  std::string why;
  ASSERT_TRUE(tracker.finishReconstruction(&why)) << why;
  EXPECT_TRUE(tracker.frozen());
  EXPECT_EQ(tracker.state(), TrackingState::Tracking);
  EXPECT_GT(tracker.mesh().vertices.size(), 10000u);
  EXPECT_FALSE(tracker.finishReconstruction(&why));

  // Live: the frozen model is not updated.
  const std::size_t blocks = tracker.volume().allocatedBlocks();
  const cv::Mat live = renderDepth(head, K, facingAtYaw(1.6f));
  const FrameReport r = tracker.process(bilateralFilterDepth(live), live);
  EXPECT_TRUE(r.tracked) << r.message;
  EXPECT_FALSE(r.integrated);
  EXPECT_EQ(tracker.volume().allocatedBlocks(), blocks);
  EXPECT_GT(cv::countNonZero(tracker.modelView().depth), 5000);
  // Where the head lies, for the next frame's segmentation: the head's pixels and a margin,
  // not the whole image; nothing while reconstructing or lost.
  const cv::Rect head_px = cv::boundingRect(live > 0);
  const cv::Rect roi = tracker.trackedHeadRoi(20);
  EXPECT_EQ((roi & head_px).area(), head_px.area());
  EXPECT_LT(roi.area(), 0.5 * K.width * K.height);

  // A restarted tracker loads the model, starts LOST, and resumes from a pose guess.
  const std::string prefix = ::testing::TempDir() + "/marvis_head_model";
  tracker.saveModel(prefix);
  KinfuTracker restarted(params, K);
  restarted.loadModel(prefix);
  EXPECT_EQ(restarted.state(), TrackingState::Lost);
  EXPECT_TRUE(restarted.trackedHeadRoi().empty());
  EXPECT_TRUE(restarted.frozen());
  restarted.setPoseGuess(tracker.pose());
  const cv::Mat next = renderDepth(head, K, facingAtYaw(1.8f));
  const FrameReport resumed = restarted.process(bilateralFilterDepth(next), next);
  EXPECT_TRUE(resumed.tracked) << resumed.message;
  EXPECT_EQ(resumed.state, TrackingState::Tracking);
  // A save that fails (its temporary file cannot be made) leaves the saved model loadable.
  ::mkdir((prefix + ".tsdf.tmp").c_str(), 0755);
  EXPECT_THROW(restarted.saveModel(prefix), std::runtime_error);
  ::rmdir((prefix + ".tsdf.tmp").c_str());
  KinfuTracker again(params, K);
  EXPECT_NO_THROW(again.loadModel(prefix));
  EXPECT_TRUE(again.frozen());
  std::remove((prefix + ".tsdf").c_str());
  std::remove((prefix + ".ply").c_str());
  EXPECT_THROW(restarted.loadModel(prefix), std::runtime_error);
}

TEST(KinfuTracker, BadInputIsRefusedClearly) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  KinfuTracker tracker(KinfuParams{}, K);
  EXPECT_THROW(tracker.process(cv::Mat(K.height, K.width, CV_16UC1, cv::Scalar(700))), std::invalid_argument);
  EXPECT_THROW(tracker.process(cv::Mat(240, 320, CV_32FC1, cv::Scalar(0.7f))), std::invalid_argument);
  EXPECT_THROW(tracker.process(cv::Mat(K.height, K.width, CV_32FC1, cv::Scalar(0.7f)), cv::Mat(10, 10, CV_32FC1)),
               std::invalid_argument);
  // No depth (all zero: NaN and zero are cut upstream): waits, no model, no crash.
  const FrameReport empty = tracker.process(cv::Mat(K.height, K.width, CV_32FC1, cv::Scalar(0)));
  EXPECT_FALSE(empty.tracked);
  EXPECT_FALSE(tracker.hasModel());
  EXPECT_NE(empty.message.find("waiting"), std::string::npos);
  PinholeCameraf bad = K;
  bad.fx = 0;
  EXPECT_THROW(KinfuTracker(KinfuParams{}, bad), std::invalid_argument);
}

namespace {
// A tracker with the head's model reconstructed from a few views and frozen.
void reconstructAndFreeze(KinfuTracker& tracker, const Sdf& head, const PinholeCameraf& K) {
  for (int k = 0; k < 6; ++k) {
    const cv::Mat depth = renderDepth(head, K, facingAtYaw(0.3f * k));
    ASSERT_TRUE(tracker.process(bilateralFilterDepth(depth), depth).tracked) << k;
  }
  ASSERT_TRUE(tracker.finishReconstruction());
}
}  // namespace

TEST(KinfuTracker, AHandInFrontOfTheFaceDoesNotLoseTheHead) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  KinfuParams params;
  params.recovery = false;
  KinfuTracker tracker(params, K);
  reconstructAndFreeze(tracker, head, K);
  // A flat "hand" 15 cm in front of the head over most of its image, and an arm beside it:
  // more live points off the head than on it.
  cv::Mat depth = renderDepth(head, K, facingAtYaw(1.6f));
  const cv::Rect face = cv::boundingRect(depth > 0);
  const cv::Rect hand(face.x - face.width, face.y + face.height / 10, face.width * 9 / 5, face.height * 4 / 5);
  depth(hand & cv::Rect(0, 0, K.width, K.height)).setTo(0.6f);
  const FrameReport r = tracker.process(bilateralFilterDepth(depth), depth);
  EXPECT_TRUE(r.tracked) << r.message;
  EXPECT_GT(r.icp.occluding_points, 0);
}

TEST(KinfuTracker, AHeadHalfOutOfViewIsDeclaredLostUntilItIsBack) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  KinfuParams params;
  params.recovery = false;
  KinfuTracker tracker(params, K);
  reconstructAndFreeze(tracker, head, K);
  const Eigen::Isometry3f last_true = facingAtYaw(1.5f);
  const cv::Mat d0 = renderDepth(head, K, last_true);
  ASSERT_TRUE(tracker.process(bilateralFilterDepth(d0), d0).tracked);
  const Eigen::Isometry3f head_from_model = last_true.inverse() * tracker.pose();
  // The head's centre on the image's right edge: about half of its face is out of view.
  Eigen::Isometry3f edge = last_true;
  edge.translation().x() = (K.width - K.cx) / K.fx * edge.translation().z();
  tracker.setPoseGuess(edge * head_from_model);
  const cv::Mat d1 = renderDepth(head, K, edge);
  const FrameReport out = tracker.process(bilateralFilterDepth(d1), d1);
  EXPECT_FALSE(out.tracked);
  EXPECT_TRUE(out.icp.ok) << out.icp.failure;
  EXPECT_EQ(out.state, TrackingState::Lost);
  EXPECT_LT(out.visible_model_share, params.min_visible_model_share);
  EXPECT_NE(out.message.find("out of view"), std::string::npos) << out.message;
  // Back in view: tracked again.
  tracker.setPoseGuess(last_true * head_from_model);
  const FrameReport back = tracker.process(bilateralFilterDepth(d0), d0);
  EXPECT_TRUE(back.tracked) << back.message;
  EXPECT_GT(back.visible_model_share, 0.95f);
}

// With clutter in view (a body, a chair) ICP can fit the model where few of its live points
// lie; a pose is published only while the model's visible surface mostly has depth at it.
TEST(KinfuTracker, AModelMostlyWithoutDepthAtItIsLost) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  KinfuParams params;
  params.recovery = false;
  KinfuTracker tracker(params, K);
  reconstructAndFreeze(tracker, head, K);
  const cv::Mat d0 = renderDepth(head, K, facingAtYaw(1.5f));
  const FrameReport first = tracker.process(bilateralFilterDepth(d0), d0);
  ASSERT_TRUE(first.tracked) << first.message;
  EXPECT_GT(first.model_support, 0.8f);
  // Only the top third of the head keeps its depth (the rest cut away, as a wrong
  // segmentation or a pose fitted to something else would leave it).
  const cv::Rect head_px = cv::boundingRect(d0 > 0);
  cv::Mat cut = d0.clone();
  cut(cv::Rect(0, head_px.y + head_px.height / 3, K.width, K.height - head_px.y - head_px.height / 3)).setTo(0.f);
  const Eigen::Isometry3f before = tracker.pose();
  const FrameReport r = tracker.process(bilateralFilterDepth(cut), cut);
  EXPECT_FALSE(r.tracked);
  EXPECT_EQ(r.state, TrackingState::Lost);
  EXPECT_LT(r.model_support, params.min_model_support);
  EXPECT_NE(r.message.find("not where the depth is"), std::string::npos) << r.message;
  EXPECT_TRUE(tracker.pose().isApprox(before)) << "the last good pose stays";
  // The whole head again: tracked.
  const FrameReport back = tracker.process(bilateralFilterDepth(d0), d0);
  EXPECT_TRUE(back.tracked) << back.message;
}

// Given the camera's whole depth, the model is contradicted only where the camera saw beyond
// it: depth the segmentation removed, or that never came back (a hand nearer than the
// sensor's range), leaves a correct pose tracked; a wall seen through the model does not.
TEST(KinfuTracker, WithTheCameraDepthOnlySurfaceSeenThroughCountsAgainstTheModel) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  const cv::Mat d0 = renderDepth(head, K, facingAtYaw(1.5f));
  const cv::Rect head_px = cv::boundingRect(d0 > 0);
  const cv::Rect below(0, head_px.y + head_px.height / 3, K.width, K.height - head_px.y - head_px.height / 3);
  cv::Mat segmented = d0.clone();  // the top third of the head kept
  segmented(below).setTo(0.f);
  cv::Mat wall = d0.clone();  // where the lower head was, the camera saw a wall 2.2 m away
  wall(below).setTo(2.2f);
  struct Case {
    const char* what;
    cv::Mat camera;
    bool tracked;
  };
  for (const Case& c :
       {Case{"segmentation removed the rest", d0, true}, Case{"no depth came back from the rest", segmented, true},
        Case{"a wall seen through the rest", wall, false}}) {
    KinfuParams params;
    params.recovery = false;
    KinfuTracker tracker(params, K);
    reconstructAndFreeze(tracker, head, K);
    ASSERT_TRUE(tracker.process(bilateralFilterDepth(d0), d0, d0).tracked) << c.what;
    const FrameReport r = tracker.process(bilateralFilterDepth(segmented), segmented, c.camera);
    EXPECT_EQ(r.tracked, c.tracked) << c.what << ": " << r.message;
    if (c.tracked)
      EXPECT_GT(r.model_support, 0.9f) << c.what;
    else
      EXPECT_LT(r.model_support, params.min_model_support) << c.what;
  }
  KinfuTracker tracker(KinfuParams{}, K);
  EXPECT_THROW(tracker.process(d0, d0, cv::Mat(240, 320, CV_32FC1, cv::Scalar(0))), std::invalid_argument);
}

// A fit that moves the head further in one frame than a head moves is refused
// (max_icp_step_deg, _m): here the bar is set below the head's 1 deg turn.
TEST(KinfuTracker, AnImplausibleStepInOneFrameIsAFailedFit) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  const cv::Mat d0 = renderDepth(head, K, facingAtYaw(1.5f)), d1 = renderDepth(head, K, facingAtYaw(2.5f));
  for (const float bar : {KinfuParams{}.max_icp_step_deg, 0.5f}) {
    KinfuParams params;
    params.recovery = false;
    params.max_icp_step_deg = bar;
    KinfuTracker tracker(params, K);
    reconstructAndFreeze(tracker, head, K);
    ASSERT_TRUE(tracker.process(bilateralFilterDepth(d0), d0).tracked);
    const FrameReport r = tracker.process(bilateralFilterDepth(d1), d1);
    if (bar > 1.f) {
      EXPECT_TRUE(r.tracked) << r.message;
    } else {
      EXPECT_FALSE(r.tracked);
      EXPECT_NE(r.icp.failure.find("implausible step"), std::string::npos) << r.icp.failure;
    }
  }
}

// The window segmentation keeps while tracking follows the head's motion: tight while it holds
// still, wider after a step, 40 px when there is no step yet.
TEST(KinfuTracker, TheTrackedWindowGrowsWithTheHeadsStep) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  KinfuParams params;
  params.recovery = false;
  KinfuTracker tracker(params, K);
  reconstructAndFreeze(tracker, head, K);
  const Eigen::Isometry3f still = facingAtYaw(1.5f);
  const cv::Mat d0 = renderDepth(head, K, still);
  auto marginOf = [&](const cv::Rect& r) {
    const cv::Rect seen = cv::boundingRect(tracker.modelView().depth > 0);
    return (r.width - seen.width) / 2;
  };
  ASSERT_TRUE(tracker.process(bilateralFilterDepth(d0), d0).tracked);
  ASSERT_TRUE(tracker.process(bilateralFilterDepth(d0), d0).tracked);
  const int held = marginOf(tracker.trackedHeadRoi());
  EXPECT_GE(held, 12);
  EXPECT_LE(held, 14) << "the head held still";
  Eigen::Isometry3f moved = still;
  moved.translation().x() += 0.012f;  // 8.4 px at 0.75 m
  const cv::Mat d1 = renderDepth(head, K, moved);
  ASSERT_TRUE(tracker.process(bilateralFilterDepth(d1), d1).tracked);
  EXPECT_NEAR(marginOf(tracker.trackedHeadRoi()), 12 + 2 * 8.4, 2.0);
  EXPECT_EQ(marginOf(tracker.trackedHeadRoi(40)), 40);
}

// After a loss the model is tracked again only by a fit whose geometry determines the pose
// (min_reacquire_eigenvalue): the head's own surface does, and with the bar set higher than
// any surface reaches, the same frame is refused and the pose stays where it was lost.
TEST(KinfuTracker, AfterALossOnlyAWellDeterminedFitIsTrackedAgain) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  const cv::Mat d0 = renderDepth(head, K, facingAtYaw(1.5f));
  const cv::Mat nothing(K.height, K.width, CV_32FC1, cv::Scalar(0));
  for (const float bar : {KinfuParams{}.min_reacquire_eigenvalue, 10.f}) {
    KinfuParams params;
    params.recovery = false;
    params.min_reacquire_eigenvalue = bar;
    KinfuTracker tracker(params, K);
    reconstructAndFreeze(tracker, head, K);
    ASSERT_TRUE(tracker.process(bilateralFilterDepth(d0), d0).tracked);
    ASSERT_EQ(tracker.process(nothing, nothing).state, TrackingState::Lost);  // the head has gone
    const Eigen::Isometry3f lost_at = tracker.pose();
    const FrameReport back = tracker.process(bilateralFilterDepth(d0), d0);
    EXPECT_GT(back.icp.min_eigenvalue, KinfuParams{}.min_reacquire_eigenvalue) << "the head determines its pose";
    if (bar < 1.f) {
      EXPECT_TRUE(back.tracked) << back.message;
    } else {
      EXPECT_FALSE(back.tracked);
      EXPECT_EQ(back.state, TrackingState::Lost);
      EXPECT_NE(back.message.find("not well determined"), std::string::npos) << back.message;
      EXPECT_TRUE(tracker.pose().isApprox(lost_at)) << "the pose stays where it was lost";
    }
  }
}

TEST(KinfuTracker, RuntimeParametersChangeAndBadOnesAreRefused) {
  KinfuParams p;
  p.tsdf.resolution = 64;  // small: this test needs no model
  KinfuTracker tracker(p, PinholeCameraf{640, 480, 525, 525, 320, 240});
  KinfuParams next = tracker.params();
  next.icp.max_distance = 0.02f;
  next.auto_finish_yaw_span_deg = 45.f;
  next.tsdf.resolution = 256;  // the volume is not reconfigurable: ignored
  tracker.setRuntimeParams(next);
  EXPECT_FLOAT_EQ(tracker.params().icp.max_distance, 0.02f);
  EXPECT_FLOAT_EQ(tracker.params().auto_finish_yaw_span_deg, 45.f);
  EXPECT_EQ(tracker.params().tsdf.resolution, 64);
  for (auto spoil :
       {+[](KinfuParams& q) { q.icp.max_distance = 0.f; }, +[](KinfuParams& q) { q.icp.max_angle_deg = 120.f; },
        +[](KinfuParams& q) { q.z_max = q.z_min; }, +[](KinfuParams& q) { q.auto_finish_min_frames = 0; }}) {
    KinfuParams bad = tracker.params();
    spoil(bad);
    EXPECT_THROW(tracker.setRuntimeParams(bad), std::invalid_argument);
  }
  EXPECT_FLOAT_EQ(tracker.params().icp.max_distance, 0.02f);
}

namespace {
// The lowest point of the tracker's model, in the scene's frame (z up), after reconstructing
// from a first view of the head alone (cut flat below the chin at z = -0.06, as the
// segmentation's head box ends there) and then views that also hold a neck below it.
float lowestModelPoint(const KinfuParams& params) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  const Sdf head_alone = [head](const Eigen::Vector3f& p) { return std::max(head(p), -0.06f - p.z()); };
  const Sdf neck = [](const Eigen::Vector3f& p) {
    const float radial = Eigen::Vector2f(p.x() + 0.01f, p.y()).norm() - 0.05f;
    return std::max(radial, std::max(p.z() + 0.03f, -0.3f - p.z()));  // from z = -0.3 m up into the head
  };
  const Sdf with_neck = [head, neck](const Eigen::Vector3f& p) { return std::min(head(p), neck(p)); };
  KinfuTracker tracker(params, K);
  Eigen::Isometry3f last;
  for (int k = 0; k < 6; ++k) {
    last = facingAtYaw(0.3f * k);
    const cv::Mat depth = renderDepth(k == 0 ? head_alone : with_neck, K, last);
    EXPECT_TRUE(tracker.process(bilateralFilterDepth(depth), depth).tracked) << k;
  }
  EXPECT_TRUE(tracker.finishReconstruction());
  const Eigen::Isometry3f scene_from_model = last.inverse() * tracker.pose();
  float lowest = 1.f;
  for (const Eigen::Vector3f& v : tracker.mesh().vertices) lowest = std::min(lowest, (scene_from_model * v).z());
  return lowest;
}
}  // namespace

TEST(KinfuTracker, NothingBelowTheFirstViewsHeadIsFused) {
  KinfuParams params;
  params.recovery = false;
  EXPECT_GT(lowestModelPoint(params), -0.065f);  // the first view's lowest head points, less a voxel or two
  params.neck_cut_m = -1;                        // no cut: the neck is in the model
  EXPECT_LT(lowestModelPoint(params), -0.15f);
}

namespace {
// RMS distance (metres) of the tracker's model to the true surface, after reconstructing a
// head from views whose silhouettes the sensor widened by 2 px: each pixel beside the head
// reports the depth of the head's edge next to it.
float modelRmsWithWidenedSilhouettes(const KinfuParams& params) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  KinfuTracker tracker(params, K);
  Eigen::Isometry3f last;
  for (int k = 0; k < 8; ++k) {
    last = facingAtYaw(0.25f * k);
    const cv::Mat depth = renderDepth(head, K, last);
    cv::Mat widened;
    cv::dilate(depth, widened, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
    depth.copyTo(widened, depth > 0);
    EXPECT_TRUE(tracker.process(bilateralFilterDepth(widened), widened).tracked) << k;
  }
  EXPECT_TRUE(tracker.finishReconstruction());
  const Eigen::Isometry3f scene_from_model = last.inverse() * tracker.pose();
  double sum = 0;
  for (const Eigen::Vector3f& v : tracker.mesh().vertices) sum += std::pow(head(scene_from_model * v), 2);
  return float(std::sqrt(sum / std::max<std::size_t>(1, tracker.mesh().vertices.size())));
}
}  // namespace

// Widened silhouettes inflate a model where it is seen edge-on; the margin keeps them out.
TEST(KinfuTracker, WidenedSilhouettesAreNotFused) {
  KinfuParams params;
  params.recovery = false;
  const float with_margin = modelRmsWithWidenedSilhouettes(params);
  params.fuse_edge_margin_px = 0;
  const float without = modelRmsWithWidenedSilhouettes(params);
  EXPECT_LT(with_margin, 0.5f * without) << with_margin << " against " << without;
}
