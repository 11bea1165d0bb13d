#include "marvis_sim/trajectory_metrics.hpp"

#include "marvis_render/volume_io.hpp"
#include "marvis_sim/recording.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace marvis_sim;

namespace {

Eigen::Isometry3d pose(double rx, double ry, double rz, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = t;
  return T;
}

// A head turning and nodding about 0.7 m in front of the camera, as in a scan.
Poses groundTruth(int n) {
  Poses gt;
  for (int i = 0; i < n; ++i) {
    const double s = double(i) / n;
    gt.push_back(pose(0.3 * std::sin(6 * s), 0.8 * std::sin(2 * M_PI * s), 0.2 * std::cos(4 * s),
                      Eigen::Vector3d(0.02 * std::sin(3 * s), -0.01 * s, 0.7 + 0.03 * std::cos(5 * s))));
  }
  return gt;
}

const Eigen::Isometry3d kGtFromEst = pose(0.4, -0.2, 1.1, Eigen::Vector3d(0.05, -0.03, 0.02));

// What a perfect tracker reports in its own model frame.
Poses perfectEstimate(const Poses& gt) {
  Poses est;
  for (const auto& g : gt) est.push_back(g * kGtFromEst);
  return est;
}

Eigen::Isometry3d headFromCamera(const Eigen::Isometry3d& camera_from_head) { return camera_from_head.inverse(); }

}  // namespace

TEST(TrajectoryMetrics, KnownRigidOffsetAlignsToZeroError) {
  const Poses gt = groundTruth(80), est = perfectEstimate(gt);
  const Eigen::Isometry3d found = alignHeadFrames(est, gt);
  EXPECT_LT((found.matrix() - kGtFromEst.matrix()).norm(), 1e-9);
  EXPECT_LT(ateRmseMm(est, gt, found), 1e-6);
  EXPECT_LT(rotationRmseDeg(est, gt, found), 1e-6);
  for (double e : overlayErrorsMm(est, gt, found, {Eigen::Vector3d(0.1, 0, 0), Eigen::Vector3d(0, 0.05, 0.08)}))
    EXPECT_LT(e, 1e-6);
  // The wrong offset is not zero error.
  EXPECT_GT(ateRmseMm(est, gt, Eigen::Isometry3d::Identity()), 10.0);
}

TEST(TrajectoryMetrics, PositionNoiseGivesItsRmse) {
  // Frames in pairs with the same true pose, the camera displaced by +e and -e in the
  // estimate's head frame: the optimal alignment is unchanged and every residual is |e|.
  const Poses base = groundTruth(40);
  Poses gt, est;
  const double e_mm = 2.5;
  for (std::size_t i = 0; i < base.size(); ++i) {
    const Eigen::Vector3d e = e_mm / 1000.0 * Eigen::Vector3d(std::cos(i), std::sin(i), std::cos(3.0 * i)).normalized();
    for (double sign : {1.0, -1.0}) {
      Eigen::Isometry3d head_est_from_camera = kGtFromEst.inverse() * headFromCamera(base[i]);
      head_est_from_camera.translation() += sign * e;
      gt.push_back(base[i]);
      est.push_back(head_est_from_camera.inverse());
    }
  }
  const Eigen::Isometry3d found = alignHeadFrames(est, gt);
  EXPECT_LT((found.matrix() - kGtFromEst.matrix()).norm(), 1e-9);
  EXPECT_NEAR(ateRmseMm(est, gt, found), e_mm, 1e-9);
  EXPECT_LT(rotationRmseDeg(est, gt, found), 1e-6);
}

TEST(TrajectoryMetrics, GaussianNoiseGivesExpectedRmse) {
  // Isotropic noise of sigma per axis: RMSE -> sigma sqrt(3) (alignment absorbs 6 of 3N dof).
  const int n = 4000;
  const Poses gt = groundTruth(n);
  Poses est = perfectEstimate(gt);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.001);
  for (auto& e : est) {
    Eigen::Isometry3d head_from_camera = e.inverse();
    head_from_camera.translation() += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    e = head_from_camera.inverse();
  }
  const double expected = std::sqrt(3.0 * (1.0 - 2.0 / n));
  EXPECT_NEAR(ateRmseMm(est, gt, alignHeadFrames(est, gt)), expected, 0.03 * expected);
}

TEST(TrajectoryMetrics, RotationNoiseGivesItsRmse) {
  // The camera turned about its own centre by +-theta in the estimate: positions unchanged.
  const Poses base = groundTruth(30);
  Poses gt, est;
  const double theta_deg = 1.5;
  for (std::size_t i = 0; i < base.size(); ++i)
    for (double sign : {1.0, -1.0}) {
      const Eigen::Vector3d axis = Eigen::Vector3d(1.0, std::sin(i), 0.5).normalized();
      Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
      turn.linear() = Eigen::AngleAxisd(sign * theta_deg * M_PI / 180.0, axis).toRotationMatrix();
      gt.push_back(base[i]);
      est.push_back((kGtFromEst.inverse() * headFromCamera(base[i]) * turn).inverse());
    }
  const Eigen::Isometry3d found = alignHeadFrames(est, gt);
  EXPECT_LT(ateRmseMm(est, gt, found), 1e-6);
  EXPECT_NEAR(rotationRmseDeg(est, gt, found), theta_deg, 1e-9);
}

TEST(TrajectoryMetrics, OverlayErrorOfPureTranslationEqualsIt) {
  const Poses gt = groundTruth(20);
  Poses est = perfectEstimate(gt);
  const Eigen::Vector3d offset(0.003, -0.004, 0.0);  // 5 mm, in the camera frame
  for (auto& e : est) e.pretranslate(offset);
  const std::vector<Eigen::Vector3d> skin = {Eigen::Vector3d(0.1, 0, 0), Eigen::Vector3d(0.05, 0.07, 0.02),
                                             Eigen::Vector3d(0.08, -0.06, -0.05)};
  for (double e : overlayErrorsMm(est, gt, kGtFromEst, skin)) EXPECT_NEAR(e, 5.0, 1e-9);
}

TEST(TrajectoryMetrics, PoseAlignmentFindsTheOffsetWhenTheHeadBarelyMoves) {
  // A head that only slides sideways: camera positions on a line, so the position-only
  // alignment cannot fix the rotation about it; whole poses can.
  Poses gt;
  for (int i = 0; i < 30; ++i) gt.push_back(pose(0, 0, 0, Eigen::Vector3d(0.001 * i, 0, 0.7)));
  const Poses est = perfectEstimate(gt);
  const Eigen::Vector3d spread = positionSpreadMm(est);
  EXPECT_NEAR(spread(0), 1000.0 * 0.001 * std::sqrt((30.0 * 30.0 - 1.0) / 12.0), 1e-6);
  EXPECT_LT(spread(1), 1e-6);
  const Eigen::Isometry3d by_poses = alignHeadFramesByPoses(est, gt);
  EXPECT_LT((by_poses.matrix() - kGtFromEst.matrix()).norm(), 1e-9);
  EXPECT_LT(rotationRmseDeg(est, gt, by_poses), 1e-6);
  // Where the positions spread, both alignments find the same offset.
  const Poses scan_gt = groundTruth(50), scan_est = perfectEstimate(scan_gt);
  EXPECT_LT((alignHeadFramesByPoses(scan_est, scan_gt).matrix() - alignHeadFrames(scan_est, scan_gt).matrix()).norm(),
            1e-9);
  EXPECT_GT(positionSpreadMm(scan_est)(1), 20.0);
}

// Each frame's rotation off by up to 0.5 deg about the head's centre, nothing else: the fit at
// the head finds the offset's translation to a fraction of a millimetre; the fit on camera
// positions, 0.7 m from that centre, puts it millimetres off.
TEST(TrajectoryMetrics, TheFitAtTheHeadIsNotLeveredByRotationNoise) {
  const Poses gt = groundTruth(60);
  Poses est;
  for (std::size_t i = 0; i < gt.size(); ++i) {
    const double s = double(i) / gt.size();
    Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();  // about the model's origin
    turn.linear() =
        Eigen::AngleAxisd(0.5 * M_PI / 180.0 * std::sin(9 * s + 1), Eigen::Vector3d(0.3, 1, 0.2).normalized())
            .toRotationMatrix();
    est.push_back(gt[i] * kGtFromEst * turn);
  }
  const Eigen::Isometry3d at_head = alignHeadFramesAtHead(est, gt), at_camera = alignHeadFrames(est, gt);
  const double head_mm = 1000 * (at_head.translation() - kGtFromEst.translation()).norm();
  const double camera_mm = 1000 * (at_camera.translation() - kGtFromEst.translation()).norm();
  EXPECT_LT(head_mm, 0.05);
  EXPECT_GT(camera_mm, 10 * head_mm);
  EXPECT_LT((alignHeadFramesAtHead(perfectEstimate(gt), gt).matrix() - kGtFromEst.matrix()).norm(), 1e-9);
  EXPECT_THROW(alignHeadFramesAtHead(Poses(2, gt[0]), Poses(2, gt[0])), std::invalid_argument);
}

TEST(TrajectoryMetrics, InvalidFramesAreSkipped) {
  const Poses gt = groundTruth(20);
  Poses est = perfectEstimate(gt);
  std::vector<bool> valid(gt.size(), true);
  est[7].translation() += Eigen::Vector3d(0.5, 0, 0);  // a lost frame
  valid[7] = false;
  const Eigen::Isometry3d found = alignHeadFrames(est, gt, valid);
  EXPECT_LT(ateRmseMm(est, gt, found, valid), 1e-6);
  EXPECT_GT(ateRmseMm(est, gt, found), 10.0);
  const auto overlay = overlayErrorsMm(est, gt, found, {Eigen::Vector3d(0.1, 0, 0)}, valid);
  EXPECT_TRUE(std::isnan(overlay[7]));
  EXPECT_LT(rmsOf(overlay), 1e-6);
}

TEST(TrajectoryMetrics, BadInputIsAClearError) {
  const Poses gt = groundTruth(10);
  EXPECT_THROW(alignHeadFrames(Poses(gt.begin(), gt.end() - 1), gt), std::invalid_argument);
  EXPECT_THROW(alignHeadFrames(gt, gt, std::vector<bool>(3, true)), std::invalid_argument);
  std::vector<bool> two(gt.size(), false);
  two[0] = two[1] = true;
  EXPECT_THROW(alignHeadFrames(gt, gt, two), std::invalid_argument);
  EXPECT_THROW(overlayErrorsMm(gt, gt, Eigen::Isometry3d::Identity(), {}), std::invalid_argument);
}

TEST(TrajectoryMetrics, MedianAndRms) {
  EXPECT_DOUBLE_EQ(medianOf({3, 1, 2}), 2);
  EXPECT_DOUBLE_EQ(medianOf({4, 1, 3, 2}), 2.5);
  EXPECT_DOUBLE_EQ(rmsOf({3, 4, std::nan("")}), std::sqrt(12.5));
}

// --- against the true head models ----------------------------------------------------------

namespace {
const std::string kData = MARVIS_SHARED_DATA;

struct TrueHead {
  marvis_render::Volume scanned;
  std::unique_ptr<HeadModel> model;
};

TrueHead loadHead(const std::string& name) {
  const HeadPreset* p = findHeadPreset(name);
  TrueHead h;
  h.scanned = marvis_render::readVolume(kData + "/volumes/" + p->file);
  h.model = std::make_unique<HeadModel>(h.scanned, p->iso, p->anatomy);
  return h;
}
}  // namespace

TEST(SkinPoints, CoverTheFaceAndLieOnTheSkin) {
  const TrueHead h = loadHead("headsq");
  const auto points = frontSkinPoints(*h.model, h.scanned, 2000);
  ASSERT_GT(points.size(), 1500u);
  double max_x = -1;
  for (const auto& p : points) max_x = std::max(max_x, p.x());
  EXPECT_NEAR(max_x, h.model->noseTip().x(), 0.003);  // the nose is among them
  // Each point lies on the iso-surface: moving it 2 mm along the outward normal puts it 2 mm off.
  std::vector<Eigen::Vector3d> normals, moved;
  for (const auto& p : points) {
    double t;
    Eigen::Vector3d n;
    ASSERT_TRUE(h.model->intersect(p + 0.01 * (p - h.model->skinBounds().center()).normalized(),
                                   -(p - h.model->skinBounds().center()).normalized(), 0.0, 0.02, t, n));
    normals.push_back(n);
    moved.push_back(p + 0.002 * n);
  }
  const SurfaceError on = surfaceErrorMm(*h.model, points, normals);
  EXPECT_LT(on.rms_mm, 0.01);
  EXPECT_EQ(on.measured, points.size());
  const SurfaceError off = surfaceErrorMm(*h.model, moved, normals);
  EXPECT_GT(off.measured, points.size() * 95 / 100);
  EXPECT_NEAR(off.median_mm, 2.0, 0.05);
  EXPECT_NEAR(off.rms_mm, 2.0, 0.3);  // thin structures (ears, nose) may cross closer
}

TEST(SkinPoints, LeaveOutTheJawProxyBelowAnMri) {
  const TrueHead h = loadHead("chris_t1");
  const auto points = frontSkinPoints(*h.model, h.scanned, 2000);
  ASSERT_GT(points.size(), 800u);
  // The scanned volume ends 70 mm above the bottom of the extended skin.
  const double extension_m = findHeadPreset("chris_t1")->anatomy.inferior_extension_mm / 1000.0;
  double min_z = 1;
  for (const auto& p : points) min_z = std::min(min_z, p.z());
  EXPECT_GT(min_z, h.model->skinBounds().min().z() + extension_m - 0.005);
  // With the extension counted as scanned (an extent that covers it) the jaw comes back.
  marvis_render::Volume covering = h.scanned;
  const int extra = int(std::ceil(2 * extension_m * 1000.0 / covering.spacing.z()));
  covering.size.z() += 2 * extra;
  covering.origin -= covering.direction.col(2) * covering.spacing.z() * extra;
  double min_z_all = 1;
  for (const auto& p : frontSkinPoints(*h.model, covering, 2000)) min_z_all = std::min(min_z_all, p.z());
  EXPECT_LT(min_z_all, min_z - 0.03);
}

TEST(SurfaceError, BadInputIsAClearError) {
  const TrueHead h = loadHead("headsq");
  EXPECT_THROW(surfaceErrorMm(*h.model, {Eigen::Vector3d::Zero()}, {}), std::invalid_argument);
  EXPECT_THROW(frontSkinPoints(*h.model, h.scanned, 0), std::invalid_argument);
}
