#include "marvis_tracking/depth_preprocessing.hpp"

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

using namespace marvis_tracking;

namespace {
double stddev(const cv::Mat& m, const cv::Rect& r, double truth) {
  double s = 0;
  int n = 0;
  for (int v = r.y; v < r.br().y; ++v)
    for (int u = r.x; u < r.br().x; ++u) {
      const double e = m.at<float>(v, u) - truth;
      s += e * e;
      ++n;
    }
  return std::sqrt(s / n);
}
}  // namespace

TEST(DepthPreprocessing, MillimetresToMetresAndBadEncodings) {
  cv::Mat mm(2, 2, CV_16UC1, cv::Scalar(700));
  mm.at<uint16_t>(0, 0) = 0;
  const cv::Mat m = depthToMetres(mm);
  EXPECT_FLOAT_EQ(m.at<float>(1, 1), 0.7f);
  EXPECT_EQ(m.at<float>(0, 0), 0.0f);
  EXPECT_THROW(depthToMetres(cv::Mat(2, 2, CV_32FC1)), std::invalid_argument);
  EXPECT_THROW(bilateralFilterDepth(mm), std::invalid_argument);
}

TEST(DepthPreprocessing, BilateralSmoothsNoiseButKeepsEdgesAndHoles) {
  cv::Mat depth(60, 80, CV_32FC1);
  std::mt19937 rng(1);
  std::normal_distribution<float> noise(0.f, 0.002f);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) depth.at<float>(v, u) = (u < 40 ? 0.7f : 0.9f) + noise(rng);
  depth.at<float>(30, 20) = 0;  // a hole
  const cv::Mat f = bilateralFilterDepth(depth);
  const cv::Rect flat(5, 35, 30, 20);  // away from the hole and the step
  EXPECT_LT(stddev(f, flat, 0.7), 0.4 * stddev(depth, flat, 0.7));
  // No mixing across a 20 cm step (far beyond sigma_c = 3 cm).
  EXPECT_NEAR(f.at<float>(30, 39), 0.7f, 0.003f);
  EXPECT_NEAR(f.at<float>(30, 40), 0.9f, 0.003f);
  EXPECT_EQ(f.at<float>(30, 20), 0.0f);
}

// The filter's own exp() and row-wise sums against the definition, summed in double with
// std::exp: holes, NaN, a step far beyond sigma_c and the image's borders included.
TEST(DepthPreprocessing, BilateralAgreesWithTheDirectSum) {
  cv::Mat depth(37, 53, CV_32FC1);
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.f, 0.01f);
  std::uniform_real_distribution<float> uniform(0.f, 1.f);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      const float p = uniform(rng);
      depth.at<float>(v, u) = p < 0.1f ? 0.f : p < 0.15f ? std::nanf("") : (u < 20 ? 0.7f : 1.1f) + noise(rng);
    }
  for (const bool disk : {false, true}) {
    BilateralParams p;
    p.disk = disk;
    const cv::Mat ours = bilateralFilterDepth(depth, p);
    double worst = 0;
    for (int v = 0; v < depth.rows; ++v)
      for (int u = 0; u < depth.cols; ++u) {
        const float z = depth.at<float>(v, u);
        if (!(z > 0)) {
          EXPECT_EQ(ours.at<float>(v, u), 0.f) << v << "," << u;
          continue;
        }
        double sum = 0, weight = 0;
        for (int dv = -p.radius; dv <= p.radius; ++dv)
          for (int du = -p.radius; du <= p.radius; ++du) {
            const int y = v + dv, x = u + du;
            if (y < 0 || x < 0 || y >= depth.rows || x >= depth.cols || (disk && du * du + dv * dv > 9)) continue;
            const double zn = depth.at<float>(y, x);
            if (!(zn > 0)) continue;
            const double w = std::exp(-(du * du + dv * dv) / (2.0 * p.sigma_d * p.sigma_d) -
                                      (zn - z) * (zn - z) / (2.0 * p.sigma_c * p.sigma_c));
            sum += w * zn;
            weight += w;
          }
        worst = std::max(worst, std::abs(ours.at<float>(v, u) - sum / weight));
      }
    EXPECT_LT(worst, 1e-6) << "disk " << disk;  // 1 um
  }
}

TEST(DepthPreprocessing, CutRemovesTheBackground) {
  cv::Mat depth(1, 3, CV_32FC1);
  depth.at<float>(0, 0) = 0.8f;
  depth.at<float>(0, 1) = 2.2f;
  depth.at<float>(0, 2) = std::nanf("");
  cutBeyond(depth, 1.3f);
  EXPECT_EQ(depth.at<float>(0, 0), 0.8f);
  EXPECT_EQ(depth.at<float>(0, 1), 0.0f);
  EXPECT_EQ(depth.at<float>(0, 2), 0.0f);
}

// depthBounds is cv::boundingRect of the pixels with depth: on random blobs (NaN, negative and
// zero are none), a single pixel at each corner, and an image with no depth.
TEST(DepthPreprocessing, DepthBoundsAreThoseOfThePixelsWithDepth) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> x(0, 639), y(0, 479), side(1, 120);
  const float none[] = {0.f, -1.f, std::numeric_limits<float>::quiet_NaN()};
  for (int trial = 0; trial < 20; ++trial) {
    cv::Mat d(480, 640, CV_32FC1, cv::Scalar(none[trial % 3]));
    for (int k = 0; k < trial % 4; ++k) cv::rectangle(d, cv::Rect(x(rng), y(rng), side(rng), side(rng)), cv::Scalar(0.8), -1);
    EXPECT_EQ(depthBounds(d), cv::boundingRect(d > 0)) << "trial " << trial;
  }
  for (const cv::Point corner : {cv::Point(0, 0), cv::Point(639, 0), cv::Point(0, 479), cv::Point(639, 479)}) {
    cv::Mat d(480, 640, CV_32FC1, cv::Scalar(0));
    d.at<float>(corner) = 1.f;
    EXPECT_EQ(depthBounds(d), cv::Rect(corner.x, corner.y, 1, 1));
  }
  EXPECT_TRUE(depthBounds(cv::Mat(480, 640, CV_32FC1, cv::Scalar(0))).empty());
}

TEST(DepthPreprocessing, VerticesAndNormalsOfATiltedPlane) {
  // Plane n . p = d with n = (0, sin 30, -cos 30) (facing the camera), through (0, 0, 0.8).
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Eigen::Vector3f n(0, std::sin(0.5236f), -std::cos(0.5236f));
  const float d = n.dot(Eigen::Vector3f(0, 0, 0.8f));
  cv::Mat depth(K.height, K.width, CV_32FC1);
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const Eigen::Vector3f ray((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1);
      depth.at<float>(v, u) = d / n.dot(ray);
    }
  const cv::Mat V = vertexMap(depth, K);
  const cv::Vec3f p = V.at<cv::Vec3f>(100, 500);
  EXPECT_NEAR(n.dot(Eigen::Vector3f(p[0], p[1], p[2])), d, 1e-6);
  EXPECT_NEAR(p[0], (500 - K.cx) * p[2] / K.fx, 1e-6);
  const cv::Mat N = normalMap(V);
  for (const cv::Point q : {cv::Point(320, 240), cv::Point(50, 400), cv::Point(600, 20)}) {
    const cv::Vec3f m = N.at<cv::Vec3f>(q);
    EXPECT_NEAR(m[0] * n.x() + m[1] * n.y() + m[2] * n.z(), 1.0, 1e-4) << q;
  }
  // No normal where there is no vertex, nor where too few neighbours are valid.
  depth(cv::Rect(0, 0, 3, 3)).setTo(0);
  const cv::Mat N2 = normalMap(vertexMap(depth, K));
  EXPECT_TRUE(std::isnan(N2.at<cv::Vec3f>(1, 1)[0]));
}

TEST(DepthPreprocessing, PyramidHalvesWithoutBlurringEdges) {
  cv::Mat depth(8, 8, CV_32FC1, cv::Scalar(1.0f));
  depth(cv::Rect(0, 0, 4, 8)).setTo(0.5f);
  depth.at<float>(0, 5) = 0;     // a hole in a 2x2 block
  depth.at<float>(2, 3) = 1.0f;  // an outlier in a block of 0.5
  const auto pyr = depthPyramid(depth, 3);
  ASSERT_EQ(pyr.size(), 3u);
  EXPECT_EQ(pyr[1].size(), cv::Size(4, 4));
  EXPECT_EQ(pyr[2].size(), cv::Size(2, 2));
  EXPECT_FLOAT_EQ(pyr[1].at<float>(0, 2), 1.0f);
  EXPECT_FLOAT_EQ(pyr[1].at<float>(1, 1), 0.5f);  // the outlier is not averaged in
  const PinholeCameraf K1 = PinholeCameraf{640, 480, 525, 525, 320, 240}.level(1);
  EXPECT_FLOAT_EQ(K1.fx, 262.5f);
  EXPECT_FLOAT_EQ(K1.cx, 159.75f);
  EXPECT_EQ(K1.width, 320);
}

// OpenCV's bilateral filter on float images uses a disk window; with the same window our
// filter must give the same answer wherever no pixel is missing (OpenCV fills borders by
// reflection, so the comparison leaves the 3-pixel border out).
TEST(DepthPreprocessing, BilateralMatchesOpenCvOnFloatDepth) {
  cv::Mat depth(48, 64, CV_32FC1);
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.f, 0.004f);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u)
      depth.at<float>(v, u) = 0.6f + 0.002f * u + (u > 30 ? 0.05f : 0.f) + noise(rng);
  BilateralParams p;
  p.disk = true;
  const cv::Mat ours = bilateralFilterDepth(depth, p);
  cv::Mat theirs;
  cv::bilateralFilter(depth, theirs, 2 * p.radius + 1, p.sigma_c, p.sigma_d);
  double worst = 0;
  for (int v = 3; v < depth.rows - 3; ++v)
    for (int u = 3; u < depth.cols - 3; ++u)
      worst = std::max(worst, double(std::abs(ours.at<float>(v, u) - theirs.at<float>(v, u))));
  EXPECT_LT(worst, 2e-5);  // OpenCV tabulates exp(); 0.02 mm
}

// Normals of a sphere seen from the camera point from its centre to the vertex.
TEST(DepthPreprocessing, NormalsOfASphere) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Eigen::Vector3f c(0.02f, -0.01f, 0.8f);
  const float r = 0.12f;
  cv::Mat depth(K.height, K.width, CV_32FC1, cv::Scalar(0));
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const Eigen::Vector3f d = Eigen::Vector3f((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.f);
      // |t d - c|^2 = r^2, nearest root; t is the depth because d.z = 1.
      const float a = d.squaredNorm(), b = -2 * d.dot(c), cc = c.squaredNorm() - r * r;
      const float disc = b * b - 4 * a * cc;
      if (disc > 0) depth.at<float>(v, u) = (-b - std::sqrt(disc)) / (2 * a);
    }
  const cv::Mat n = normalMap(vertexMap(depth, K));
  const cv::Mat verts = vertexMap(depth, K);
  int checked = 0;
  double worst_deg = 0;
  for (int v = 0; v < K.height; v += 7)
    for (int u = 0; u < K.width; u += 7) {
      const cv::Vec3f nv = n.at<cv::Vec3f>(v, u), p = verts.at<cv::Vec3f>(v, u);
      if (std::isnan(nv[2])) continue;
      const Eigen::Vector3f truth = (Eigen::Vector3f(p[0], p[1], p[2]) - c).normalized();
      if (truth.z() > -0.5f) continue;  // grazing rims: the window straddles the silhouette
      worst_deg =
          std::max(worst_deg, std::acos(std::min(1.f, truth.dot(Eigen::Vector3f(nv[0], nv[1], nv[2])))) * 180 / M_PI);
      ++checked;
    }
  EXPECT_GT(checked, 250);  // every 7th pixel of the cap facing the camera
  EXPECT_LT(worst_deg, 1.0);
}

TEST(DepthPreprocessing, SmallestEigenvectorAgreesWithEigensSolver) {
  // Covariances of noisy patches, flat to strongly curved (second eigenvalue down to twice the
  // smallest), in any orientation: the eigenvector of the smallest eigenvalue to 0.01 deg.
  std::mt19937 rng(7);
  std::normal_distribution<float> gauss(0.f, 1.f);
  std::uniform_real_distribution<float> ratio(0.f, 0.5f);
  double worst_deg = 0;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Matrix3f Q =
        Eigen::Quaternionf(gauss(rng), gauss(rng), gauss(rng), gauss(rng)).normalized().toRotationMatrix();
    const float l2 = 1e-5f, l1 = l2 * (0.3f + ratio(rng)), l0 = l1 * ratio(rng);
    const Eigen::Matrix3f C = Q * Eigen::Vector3f(l0, l1, l2).asDiagonal() * Q.transpose();
    const float c[6] = {C(0, 0), C(0, 1), C(0, 2), C(1, 1), C(1, 2), C(2, 2)};
    float n[3];
    ASSERT_TRUE(smallestEigenvector(c, n)) << i;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> exact(C.cast<double>());
    // The angle from the cross product: acos near 1 would read float rounding as 0.02 deg.
    const Eigen::Vector3d e = exact.eigenvectors().col(0), m(n[0], n[1], n[2]);
    worst_deg = std::max(worst_deg, std::atan2(e.cross(m).norm(), std::abs(e.dot(m))) * 180 / M_PI);
  }
  EXPECT_LT(worst_deg, 0.01);
  // Points on a line (two eigenvalues ~0) or none at all: no normal.
  const float line[6] = {1e-5f, 0, 0, 0, 0, 0}, zero[6] = {0, 0, 0, 0, 0, 0};
  float n[3];
  EXPECT_FALSE(smallestEigenvector(line, n));
  EXPECT_FALSE(smallestEigenvector(zero, n));
}

// eraseAtEdges against known answers: a disc loses a ring as wide as the radius (the disc's
// mask eroded by a square), a step loses the radius on either side of its jump and its own
// pixels, a gentle slope and the image's border lose nothing, a NaN is a hole.
TEST(DepthPreprocessing, EdgesAreErasedByTheRadius) {
  cv::Mat disc(120, 160, CV_32FC1, cv::Scalar(0));
  cv::circle(disc, cv::Point(80, 60), 40, cv::Scalar(0.8), -1);
  cv::Mat out;
  eraseAtEdges(disc, 2, 0.02f, out);
  cv::Mat kept;
  cv::erode(disc > 0, kept, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  EXPECT_EQ(cv::countNonZero((out > 0) != kept), 0);
  EXPECT_EQ(cv::countNonZero(out != disc & kept), 0);  // what is kept keeps its depth

  cv::Mat step(60, 80, CV_32FC1);
  for (int v = 0; v < step.rows; ++v)
    for (int u = 0; u < step.cols; ++u) step.at<float>(v, u) = u < 40 ? 0.6f + 0.0005f * u : 0.9f;
  step.at<float>(30, 10) = std::numeric_limits<float>::quiet_NaN();
  eraseAtEdges(step, 2, 0.02f, out);
  for (int v = 0; v < step.rows; ++v)
    for (int u = 0; u < step.cols; ++u) {
      const bool near_step = u >= 37 && u <= 42;  // the jump's pixels 39 and 40, and 2 either side
      const bool near_nan = std::abs(v - 30) <= 2 && std::abs(u - 10) <= 2;
      if (near_step || near_nan)
        EXPECT_EQ(out.at<float>(v, u), 0.f) << u << "," << v;
      else
        EXPECT_EQ(out.at<float>(v, u), step.at<float>(v, u)) << u << "," << v;
    }
  EXPECT_THROW(eraseAtEdges(cv::Mat(4, 4, CV_16UC1), 2, 0.02f, out), std::invalid_argument);
  EXPECT_THROW(eraseAtEdges(step, 255, 0.02f, out), std::invalid_argument);  // beyond a byte's gaps
}

// ... and against a direct per-pixel definition on random blobs at random depths, touching
// the image's border, with holes inside, for radii 0 to 3.
TEST(DepthPreprocessing, EdgesAgreeWithTheirDefinition) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> x(-10, 100), y(-10, 70), side(1, 40);
  std::uniform_real_distribution<float> z(0.5f, 1.2f);
  const float jump = 0.02f;
  for (int trial = 0; trial < 24; ++trial) {
    cv::Mat d(64, 96, CV_32FC1, cv::Scalar(0));
    for (int k = 0; k < 1 + trial % 5; ++k) cv::rectangle(d, cv::Rect(x(rng), y(rng), side(rng), side(rng)), cv::Scalar(z(rng)), -1);
    for (int k = 0; k < trial % 3; ++k) d.at<float>(y(rng) & 63, x(rng) & 63) = std::numeric_limits<float>::quiet_NaN();
    const int radius = trial % 4;
    auto depth = [&](int u, int v) { return d.at<float>(std::clamp(v, 0, d.rows - 1), std::clamp(u, 0, d.cols - 1)); };
    auto isEdge = [&](int u, int v) {
      const float c = depth(u, v);
      if (!(c > 0)) return true;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) {
          const float n = depth(u + du, v + dv);
          if (n > 0 && std::abs(n - c) > jump) return true;
        }
      return false;
    };
    cv::Mat out;
    eraseAtEdges(d, radius, jump, out);
    for (int v = 0; v < d.rows; ++v)
      for (int u = 0; u < d.cols; ++u) {
        bool near = false;
        for (int dv = -radius; dv <= radius; ++dv)
          for (int du = -radius; du <= radius; ++du) {
            const int uu = u + du, vv = v + dv;
            if (uu >= 0 && vv >= 0 && uu < d.cols && vv < d.rows && isEdge(uu, vv)) near = true;
          }
        const float expected = near ? 0.f : d.at<float>(v, u);
        ASSERT_EQ(out.at<float>(v, u), expected) << "trial " << trial << " at " << u << "," << v;
      }
  }
}
