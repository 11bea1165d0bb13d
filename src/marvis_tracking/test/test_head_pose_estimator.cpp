// The head-pose estimator on an analytic head: an ellipsoid (x out of the face, y left, z up)
// with a sphere for a nose below its centre, so that no rotation maps the surface onto itself.
// Depth is ray cast exactly, given sensor-like noise, and turned into vertex and normal maps by
// the tracker's own pre-processing.
#include "marvis_tracking/depth_preprocessing.hpp"
#include "marvis_tracking/head_pose_estimator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

using namespace marvis_tracking;
using Eigen::Vector3f;

namespace {

const Vector3f kAxes(0.095f, 0.075f, 0.115f);  // ellipsoid semi-axes (m)
const Vector3f kNose(0.085f, 0.0f, -0.02f);    // nose sphere centre (head frame)
const float kNoseRadius = 0.025f;
const float kDeg = float(M_PI / 180.0);

// Entry distance of o + t d into the sphere |x - c| = r (d unit), or +inf.
float sphereEntry(const Vector3f& o, const Vector3f& d, const Vector3f& c, float r) {
  const Vector3f oc = o - c;
  const float b = oc.dot(d), disc = b * b - (oc.squaredNorm() - r * r);
  if (disc < 0) return std::numeric_limits<float>::infinity();
  const float t = -b - std::sqrt(disc);
  return t > 0 ? t : std::numeric_limits<float>::infinity();
}

bool insideEllipsoid(const Vector3f& p) { return p.cwiseQuotient(kAxes).squaredNorm() < 1.0f; }

// First hit of a head-frame ray with the union of ellipsoid and nose: the entry point of
// whichever solid the ray enters first.
float headEntry(const Vector3f& o, const Vector3f& d) {
  // Ellipsoid: a unit sphere after scaling by 1/axes (t keeps its meaning).
  const Vector3f os = o.cwiseQuotient(kAxes), ds = d.cwiseQuotient(kAxes);
  const float a = ds.squaredNorm(), b = os.dot(ds), c = os.squaredNorm() - 1;
  const float disc = b * b - a * c;
  float te = std::numeric_limits<float>::infinity();
  if (disc >= 0) {
    const float t = (-b - std::sqrt(disc)) / a;
    if (t > 0) te = t;
  }
  return std::min(te, sphereEntry(o, d, kNose, kNoseRadius));
}

// Depth (m) of the head seen at camera_from_head, 0 where it is missed; optional extra
// sphere (camera frame) for scenes without a head.
cv::Mat renderDepth(const PinholeCameraf& K, const Eigen::Isometry3f* camera_from_head, float noise_m,
                    const Vector3f* ball = nullptr, float ball_radius = 0, float plane_z = 0) {
  cv::Mat depth(K.height, K.width, CV_32FC1, cv::Scalar(0));
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0, noise_m);
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const Vector3f ray((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0f);  // vertexMap's pixel centres
      const Vector3f dir = ray.normalized();
      float t = std::numeric_limits<float>::infinity();
      if (camera_from_head) {
        const Eigen::Isometry3f head_from_camera = camera_from_head->inverse();
        t = headEntry(head_from_camera.translation(), head_from_camera.linear() * dir);
      }
      if (ball) t = std::min(t, sphereEntry(Vector3f::Zero(), dir, *ball, ball_radius));
      if (plane_z > 0) t = std::min(t, plane_z / dir.z());
      if (std::isfinite(t)) depth.at<float>(v, u) = t * dir.z() + noise(rng);
    }
  return depth;
}

struct Maps {
  cv::Mat vertices, normals;
};
Maps toMaps(const cv::Mat& depth, const PinholeCameraf& K) {
  Maps m;
  m.vertices = vertexMap(depth, K);
  m.normals = normalMap(m.vertices);
  return m;
}

// Model: the front part (x > -3 cm) of the analytic surface, Fibonacci-sampled, outward normals.
void headModel(std::vector<Vector3f>& points, std::vector<Vector3f>& normals) {
  auto fibonacci = [](int i, int n) {
    const float z = 1 - 2 * (i + 0.5f) / n, r = std::sqrt(1 - z * z), phi = i * 2.39996323f;
    return Vector3f(r * std::cos(phi), r * std::sin(phi), z);
  };
  for (int i = 0, n = 60000; i < n; ++i) {
    const Vector3f u = fibonacci(i, n), p = u.cwiseProduct(kAxes);
    if (p.x() < -0.03f || (p - kNose).norm() < kNoseRadius) continue;
    points.push_back(p);
    normals.push_back(p.cwiseQuotient(kAxes.cwiseProduct(kAxes)).normalized());
  }
  for (int i = 0, n = 6000; i < n; ++i) {
    const Vector3f u = fibonacci(i, n), p = kNose + kNoseRadius * u;
    if (insideEllipsoid(p)) continue;
    points.push_back(p);
    normals.push_back(u);
  }
}

// Head facing the camera (head x to camera -z, head z to image up) at distance z, then
// turned by yaw (about head z), pitch (head y) and roll (head x), shifted by `shift`.
Eigen::Isometry3f headPose(float yaw_deg, float pitch_deg, float roll_deg, const Vector3f& position) {
  Eigen::Matrix3f neutral;
  neutral.col(0) = Vector3f(0, 0, -1);
  neutral.col(1) = Vector3f(1, 0, 0);
  neutral.col(2) = Vector3f(0, -1, 0);
  Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
  T.linear() = neutral * (Eigen::AngleAxisf(yaw_deg * kDeg, Vector3f::UnitZ()) *
                          Eigen::AngleAxisf(pitch_deg * kDeg, Vector3f::UnitY()) *
                          Eigen::AngleAxisf(roll_deg * kDeg, Vector3f::UnitX()))
                             .toRotationMatrix();
  T.translation() = position;
  return T;
}

float rotationErrorDeg(const Eigen::Matrix3f& a, const Eigen::Matrix3f& b) {
  return Eigen::AngleAxisf(a.transpose() * b).angle() / kDeg;
}

class HeadPoseEstimatorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::vector<Vector3f> p, n;
    headModel(p, n);
    estimator_ = new HeadPoseEstimator();
    estimator_->train(p, n);
  }
  static void TearDownTestSuite() { delete estimator_; }
  static HeadPoseEstimator* estimator_;
  PinholeCameraf K_{640, 480, 525, 525, 320, 240};
};
HeadPoseEstimator* HeadPoseEstimatorTest::estimator_ = nullptr;

}  // namespace

TEST_F(HeadPoseEstimatorTest, RecoversKnownPoses) {
  ASSERT_TRUE(estimator_->trained());
  EXPECT_GT(estimator_->modelSampleCount(), 300u);
  const Eigen::Isometry3f poses[] = {
      headPose(0, 0, 0, {0, 0, 0.75f}),
      headPose(35, 0, 0, {0.05f, -0.03f, 0.7f}),
      headPose(-40, 15, 0, {-0.08f, 0.02f, 0.8f}),
      headPose(10, -20, 12, {0.02f, 0.05f, 0.65f}),
      headPose(-15, 10, -20, {0.0f, -0.05f, 0.9f}),
      headPose(60, 0, 5, {0.0f, 0.0f, 0.75f}),
  };
  for (const Eigen::Isometry3f& truth : poses) {
    const Maps maps = toMaps(renderDepth(K_, &truth, 0.0015f), K_);
    const auto est = estimator_->estimate(maps.vertices, maps.normals);
    ASSERT_TRUE(est.has_value()) << "no pose for\n" << truth.matrix();
    const Vector3f true_centre = truth * estimator_->modelCentre();
    EXPECT_LT(rotationErrorDeg(est->camera_from_model.linear(), truth.linear()), 3.0f) << truth.matrix();
    EXPECT_LT((est->head_centre - true_centre).norm(), 0.005f) << truth.matrix();
    EXPECT_GT(est->inlier_ratio, 0.8f);
    EXPECT_GT(est->ms, 0.0);
  }
}

TEST_F(HeadPoseEstimatorTest, HeadHalfOutOfViewAndFaceBoxHint) {
  // Head centre near the image's right edge: only its left part is seen.
  const Eigen::Isometry3f edge = headPose(-10, 5, 0, {0.4f, 0.0f, 0.75f});
  Maps maps = toMaps(renderDepth(K_, &edge, 0.0015f), K_);
  auto est = estimator_->estimate(maps.vertices, maps.normals);
  ASSERT_TRUE(est.has_value());
  EXPECT_LT(rotationErrorDeg(est->camera_from_model.linear(), edge.linear()), 5.0f);
  EXPECT_LT((est->head_centre - edge * estimator_->modelCentre()).norm(), 0.01f);

  // A face box (as the face detector would give) around the nose.
  const Eigen::Isometry3f frontal = headPose(5, 0, 0, {0.0f, 0.0f, 0.7f});
  maps = toMaps(renderDepth(K_, &frontal, 0.0015f), K_);
  const Vector3f nose = frontal * kNose;
  const int u = int(K_.fx * nose.x() / nose.z() + K_.cx), v = int(K_.fy * nose.y() / nose.z() + K_.cy);
  est = estimator_->estimate(maps.vertices, maps.normals, cv::Rect(u - 50, v - 60, 100, 100));
  ASSERT_TRUE(est.has_value());
  EXPECT_LT(rotationErrorDeg(est->camera_from_model.linear(), frontal.linear()), 5.0f);
  EXPECT_LT((est->head_centre - frontal * estimator_->modelCentre()).norm(), 0.01f);
}

TEST_F(HeadPoseEstimatorTest, FaceBoxIsAHintNotARequirement) {
  std::vector<Vector3f> p, n;
  headModel(p, n);
  HeadPoseEstimatorParams only_roi;
  only_roi.roi_fallback = false;
  HeadPoseEstimator strict(only_roi);
  strict.train(p, n);
  const Eigen::Isometry3f truth = headPose(-20, 10, 0, {0.05f, 0.0f, 0.75f});
  const Maps maps = toMaps(renderDepth(K_, &truth, 0.0015f), K_);
  const Vector3f nose = truth * kNose;
  const int u = int(K_.fx * nose.x() / nose.z() + K_.cx), v = int(K_.fy * nose.y() / nose.z() + K_.cy);
  const cv::Rect on_face(u - 45, v - 55, 90, 90), beside_head(10, 10, 80, 80);
  auto est = strict.estimate(maps.vertices, maps.normals, on_face);
  ASSERT_TRUE(est.has_value());
  EXPECT_LT(rotationErrorDeg(est->camera_from_model.linear(), truth.linear()), 5.0f);
  // A box off the head: nothing inside it, so nothing without the fallback ...
  EXPECT_FALSE(strict.estimate(maps.vertices, maps.normals, beside_head).has_value());
  // ... and the right pose from the whole image with it.
  est = estimator_->estimate(maps.vertices, maps.normals, beside_head);
  ASSERT_TRUE(est.has_value());
  EXPECT_LT(rotationErrorDeg(est->camera_from_model.linear(), truth.linear()), 3.0f);
  EXPECT_LT((est->head_centre - truth * estimator_->modelCentre()).norm(), 0.005f);
}

TEST_F(HeadPoseEstimatorTest, NoHeadGivesNothing) {
  const cv::Mat empty(K_.height, K_.width, CV_32FC3, cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
  EXPECT_FALSE(estimator_->estimate(empty, empty).has_value());
  // A wall at 0.8 m.
  Maps maps = toMaps(renderDepth(K_, nullptr, 0.0015f, nullptr, 0, 0.8f), K_);
  EXPECT_FALSE(estimator_->estimate(maps.vertices, maps.normals).has_value());
  // A ball the size of a fist.
  const Vector3f ball(0.05f, 0.0f, 0.7f);
  maps = toMaps(renderDepth(K_, nullptr, 0.0015f, &ball, 0.05f), K_);
  EXPECT_FALSE(estimator_->estimate(maps.vertices, maps.normals).has_value());
  // The ball in front of a wall at 0.9 m.
  maps = toMaps(renderDepth(K_, nullptr, 0.0015f, &ball, 0.05f, 0.9f), K_);
  EXPECT_FALSE(estimator_->estimate(maps.vertices, maps.normals).has_value());
}

TEST(HeadPoseEstimator, BadInputGivesClearErrors) {
  HeadPoseEstimator untrained;
  EXPECT_FALSE(untrained.trained());
  const cv::Mat maps(48, 64, CV_32FC3, cv::Scalar::all(0.5));
  EXPECT_THROW(untrained.estimate(maps, maps), std::logic_error);
  EXPECT_THROW(untrained.modelCentre(), std::logic_error);

  std::vector<Vector3f> p, n;
  headModel(p, n);
  EXPECT_THROW(untrained.train(p, std::vector<Vector3f>(n.begin(), n.end() - 1)), std::invalid_argument);
  EXPECT_THROW(untrained.train({Vector3f::Zero()}, {Vector3f::UnitX()}), std::invalid_argument);
  std::vector<Vector3f> bad = p;
  bad[10].x() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(untrained.train(bad, n), std::invalid_argument);
  bad = n;
  bad[10] *= 3.0f;
  EXPECT_THROW(untrained.train(p, bad), std::invalid_argument);
  bad = p;
  for (Vector3f& q : bad) q *= 1000.0f;  // millimetres
  EXPECT_THROW(untrained.train(bad, n), std::invalid_argument);
  EXPECT_FALSE(untrained.trained());

  HeadPoseEstimatorParams params;
  params.sample_step = 0;
  EXPECT_THROW(HeadPoseEstimator{params}, std::invalid_argument);
  params = {};
  params.min_inlier_ratio = 2;
  EXPECT_THROW(HeadPoseEstimator{params}, std::invalid_argument);
  params = {};
  params.roi_scale = 0.5f;
  EXPECT_THROW(HeadPoseEstimator{params}, std::invalid_argument);

  HeadPoseEstimator estimator;
  estimator.train(p, n);
  EXPECT_THROW(estimator.estimate(cv::Mat(48, 64, CV_32FC1), cv::Mat(48, 64, CV_32FC1)), std::invalid_argument);
  EXPECT_THROW(estimator.estimate(maps, cv::Mat(40, 64, CV_32FC3)), std::invalid_argument);
  EXPECT_THROW(estimator.estimate(cv::Mat(), cv::Mat()), std::invalid_argument);
  EXPECT_THROW(estimator.estimate(maps, maps, cv::Rect(100, 100, 10, 10)), std::invalid_argument);
  // Constant, non-surface input is not a head.
  EXPECT_FALSE(estimator.estimate(maps, maps).has_value());
}
