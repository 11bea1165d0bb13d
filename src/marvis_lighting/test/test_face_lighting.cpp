// Lighting from a face, with known answers on a rendered Lambertian sphere: normals from its
// depth, the irradiance of a known SH recovered over the normals the camera sees, the light's
// direction, and robustness to a highlight and a dark patch (hair) on the skin.
#include "marvis_lighting/face_lighting.hpp"
#include "marvis_lighting/light_probe.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>

using namespace marvis_lighting;

namespace {

constexpr double kF = 500, kCx = 159.5, kCy = 119.5;
const Eigen::Vector3d kCentre(0.0, 0.0, 0.5);
constexpr double kRadius = 0.1;

// A sphere 0.5 m ahead: depth (metres) and its exact normals.
void renderSphere(cv::Mat& depth, cv::Mat& normals) {
  depth = cv::Mat::zeros(240, 320, CV_32FC1);
  normals = cv::Mat::zeros(240, 320, CV_32FC3);
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) {
      const Eigen::Vector3d ray = Eigen::Vector3d((x - kCx) / kF, (y - kCy) / kF, 1).normalized();
      const double b = ray.dot(kCentre), disc = b * b - (kCentre.squaredNorm() - kRadius * kRadius);
      if (disc <= 0) continue;
      const Eigen::Vector3d p = (b - std::sqrt(disc)) * ray, n = (p - kCentre).normalized();
      depth.at<float>(y, x) = float(p.z());
      normals.at<cv::Vec3f>(y, x) = cv::Vec3f(float(n.x()), float(n.y()), float(n.z()));
    }
}

// The sphere's image under `sh` with albedo `albedo` (per pixel: 1 = the prior), gamma 2.2.
cv::Mat shadeSphere(const cv::Mat& normals, const ShCoefficients& sh, const Eigen::Vector3d& albedo,
                    const cv::Mat& albedo_scale = cv::Mat()) {
  cv::Mat rgb(normals.size(), CV_8UC3, cv::Scalar::all(0));
  for (int y = 0; y < rgb.rows; ++y)
    for (int x = 0; x < rgb.cols; ++x) {
      const cv::Vec3f& n = normals.at<cv::Vec3f>(y, x);
      if (n[0] == 0 && n[1] == 0 && n[2] == 0) continue;
      const double k = albedo_scale.empty() ? 1.0 : albedo_scale.at<float>(y, x);
      const Eigen::Vector3d v =
          k * albedo.cwiseProduct(irradiance(sh, Eigen::Vector3d(n[0], n[1], n[2])).cwiseMax(0.0)) / M_PI;
      for (int c = 0; c < 3; ++c)
        rgb.at<cv::Vec3b>(y, x)[c] =
            cv::saturate_cast<uchar>(std::lround(255 * std::pow(std::min(1.0, v[c]), 1 / 2.2)));
    }
  return rgb;
}

// Light from the camera's upper left, in front of the sphere, over an ambient term.
ShCoefficients frontLight() {
  ShCoefficients sh;
  const Eigen::Vector3d to_light = Eigen::Vector3d(-0.5, -0.5, -0.7).normalized();
  const auto y = shBasis(to_light);
  for (int i = 0; i < kShCount; ++i) sh.rgb[i] = Eigen::Vector3d(1.0, 0.9, 0.8) * 2.5 * y[i];
  sh.rgb[0] += Eigen::Vector3d::Constant(1.2);
  return sh;
}

// Largest relative irradiance error over the normals the camera sees.
double visibleIrradianceError(const ShCoefficients& estimate, const ShCoefficients& truth, const cv::Mat& normals) {
  double worst = 0, top = 0;
  for (auto it = normals.begin<cv::Vec3f>(); it != normals.end<cv::Vec3f>(); ++it)
    if ((*it)[2] < -0.3) top = std::max(top, irradiance(truth, Eigen::Vector3d((*it)[0], (*it)[1], (*it)[2])).y());
  for (auto it = normals.begin<cv::Vec3f>(); it != normals.end<cv::Vec3f>(); ++it) {
    if (!((*it)[2] < -0.3)) continue;
    const Eigen::Vector3d n((*it)[0], (*it)[1], (*it)[2]);
    worst = std::max(worst, std::abs(irradiance(estimate, n).y() - irradiance(truth, n).y()) / top);
  }
  return worst;
}

}  // namespace

TEST(FaceLighting, NormalsFromDepthFollowTheSurface) {
  cv::Mat depth, truth;
  renderSphere(depth, truth);
  const cv::Mat normals = normalsFromDepth(depth, kF, kF, kCx, kCy);
  int checked = 0;
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x) {
      const cv::Vec3f& t = truth.at<cv::Vec3f>(y, x);
      if (!(t[2] < -0.5)) continue;  // away from the silhouette
      const cv::Vec3f& n = normals.at<cv::Vec3f>(y, x);
      ASSERT_GT(n.dot(t), std::cos(2 * M_PI / 180)) << x << "," << y;
      ++checked;
    }
  EXPECT_GT(checked, 5000);
  EXPECT_EQ(normals.at<cv::Vec3f>(5, 5), cv::Vec3f(0, 0, 0));  // no surface there
}

TEST(FaceLighting, RecoversTheLightOnALambertianSphere) {
  cv::Mat depth, normals;
  renderSphere(depth, normals);
  FaceLightingParams params;
  params.band2_ridge = 1e-6;  // the model fitted freely: exact on exact data
  const ShCoefficients truth = frontLight();
  const cv::Mat rgb = shadeSphere(normals, truth, params.albedo);
  const auto samples = faceSamples(rgb, normals, cv::Mat(), kF, kF, kCx, kCy, params);
  std::string why;
  FaceLightingFit fit;
  const auto sh = estimateShFromFace(samples, params, why, &fit);
  ASSERT_TRUE(sh) << why;
  EXPECT_GT(fit.inliers, 0.9 * fit.samples);
  EXPECT_LT(visibleIrradianceError(*sh, truth, normals), 0.02);
  EXPECT_GT(dominantLight(*sh).direction.dot(dominantLight(truth).direction), std::cos(5 * M_PI / 180));
  EXPECT_NEAR(sh->rgb[0].y(), truth.rgb[0].y(), 0.1 * truth.rgb[0].y());
}

TEST(FaceLighting, AHighlightAndHairDoNotPullTheFit) {
  cv::Mat depth, normals;
  renderSphere(depth, normals);
  FaceLightingParams params;
  params.band2_ridge = 1e-6;
  const ShCoefficients truth = frontLight();
  // A quarter of the visible skin is dark (hair, albedo x 0.25) and a disc 40 % brighter (a
  // highlight that does not clip).
  cv::Mat albedo(normals.size(), CV_32FC1, cv::Scalar(1.0f));
  albedo(cv::Rect(100, 60, 120, 30)).setTo(0.25f);
  cv::circle(albedo, cv::Point(140, 140), 14, cv::Scalar(1.4f), -1);
  const cv::Mat rgb = shadeSphere(normals, truth, params.albedo, albedo);
  std::string why;
  const auto sh = estimateShFromFace(faceSamples(rgb, normals, cv::Mat(), kF, kF, kCx, kCy, params), params, why);
  ASSERT_TRUE(sh) << why;
  EXPECT_LT(visibleIrradianceError(*sh, truth, normals), 0.06);
  EXPECT_GT(dominantLight(*sh).direction.dot(dominantLight(truth).direction), std::cos(8 * M_PI / 180));
}

TEST(FaceLighting, TheDefaultRidgeKeepsTheLightsDirection) {
  // A room's light is smoother than one lobe: band 2 at 30 % of it. Held small by the default
  // ridge, band 2 cannot turn the direction.
  cv::Mat depth, normals;
  renderSphere(depth, normals);
  const FaceLightingParams params;
  ShCoefficients truth = frontLight();
  for (int i = 4; i < kShCount; ++i) truth.rgb[i] *= 0.3;
  std::string why;
  const auto sh = estimateShFromFace(
      faceSamples(shadeSphere(normals, truth, params.albedo), normals, cv::Mat(), kF, kF, kCx, kCy, params), params,
      why);
  ASSERT_TRUE(sh) << why;
  EXPECT_GT(dominantLight(*sh).direction.dot(dominantLight(truth).direction), std::cos(10 * M_PI / 180));
  EXPECT_LT(visibleIrradianceError(*sh, truth, normals), 0.1);
}

TEST(FaceLighting, TooFewPixelsOrBadInputAreRefused) {
  FaceLightingParams params;
  std::string why;
  EXPECT_FALSE(estimateShFromFace({}, params, why));
  EXPECT_NE(why.find("too few face pixels"), std::string::npos) << why;
  EXPECT_THROW(faceSamples(cv::Mat(10, 10, CV_8UC3), cv::Mat(12, 10, CV_32FC3), cv::Mat(), kF, kF, kCx, kCy, params),
               std::invalid_argument);
  EXPECT_THROW(normalsFromDepth(cv::Mat(10, 10, CV_16UC1), kF, kF, kCx, kCy), std::invalid_argument);
}
