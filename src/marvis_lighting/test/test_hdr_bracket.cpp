// Exposure bracketing with known answers: a synthetic bracket of a known radiance merges back
// to it (and to what OpenCV's MergeDebevec gives), the response of a gamma camera is recovered
// from brackets, a ball that moves between frames still merges to its radiance, and bad
// brackets are refused with a reason.
#include "marvis_lighting/hdr_bracket.hpp"
#include "marvis_lighting/light_probe.hpp"
#include "marvis_lighting/mirror_ball.hpp"
#include "marvis_lighting/probe_estimator.hpp"

#include <gtest/gtest.h>
#include <opencv2/photo.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>

using namespace marvis_lighting;

namespace {

// An 8-bit gamma-2.2 camera: radiance x exposure, clipped at 1, rounded.
cv::Mat expose(const cv::Mat& radiance, double exposure, double gamma = 2.2) {
  cv::Mat out(radiance.size(), CV_8UC3);
  for (int y = 0; y < radiance.rows; ++y)
    for (int x = 0; x < radiance.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        const double v = std::min(1.0, double(radiance.at<cv::Vec3f>(y, x)[c]) * exposure);
        out.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uchar>(std::lround(255 * std::pow(v, 1 / gamma)));
      }
  return out;
}

// Radiance spanning five decades: log-uniform over columns, a little apart per channel.
cv::Mat radianceRamp(int width, int height) {
  cv::Mat r(height, width, CV_32FC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      for (int c = 0; c < 3; ++c) {
        const double t = 0.9 * x / width + 0.03 * c + 0.01 * y / height;
        r.at<cv::Vec3f>(y, x)[c] = float(1e-3 * std::pow(10.0, 5 * t));
      }
  return r;
}

// Largest coefficient error relative to the constant term (ARA blows up on the near-zero
// coefficients of a symmetric environment).
double worstCoefficientError(const ShCoefficients& estimate, const ShCoefficients& truth) {
  const auto e = greySh(estimate), t = greySh(truth);
  double worst = 0;
  for (int i = 0; i < kShCount; ++i) worst = std::max(worst, std::abs(e[i] - t[i]) / std::abs(t[0]));
  return worst;
}

std::vector<cv::Mat> bracketOf(const cv::Mat& radiance, const std::vector<double>& exposures) {
  std::vector<cv::Mat> frames;
  for (double e : exposures) frames.push_back(expose(radiance, e));
  return frames;
}

}  // namespace

TEST(HdrBracket, MergingAKnownBracketRecoversItsRadiance) {
  const cv::Mat radiance = radianceRamp(400, 20);
  const std::vector<double> exposures{1.0, 1.0 / 8, 1.0 / 64};  // three stops apart
  const std::vector<cv::Mat> frames = bracketOf(radiance, exposures);
  const cv::Mat merged = mergeBracket(frames, exposures, ResponseCurve::fromGamma(2.2));
  // OpenCV's merge on the same frames with the same response (its log-domain mean).
  cv::Mat response(256, 1, CV_32FC3), opencv;
  for (int v = 0; v < 256; ++v) response.at<cv::Vec3f>(v, 0) = cv::Vec3f::all(float(std::pow(v / 255.0, 2.2)));
  std::vector<float> times(exposures.begin(), exposures.end());
  cv::createMergeDebevec()->process(frames, opencv, times, response);
  int checked = 0;
  double worst = 0, mean_error = 0, opencv_difference = 0;
  int compared = 0;
  for (int y = 0; y < radiance.rows; ++y)
    for (int x = 0; x < radiance.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        const double truth = radiance.at<cv::Vec3f>(y, x)[c];
        // Well exposed by some frame: 8-bit value 20..235 at one of the exposures.
        bool exposed = false;
        for (double e : exposures)
          exposed |= truth * e > std::pow(20 / 255.0, 2.2) && truth * e < std::pow(235 / 255.0, 2.2);
        if (!exposed) continue;
        ++checked;
        const double error = std::abs(merged.at<cv::Vec3f>(y, x)[c] / truth - 1);
        worst = std::max(worst, error);
        mean_error += error;
        // OpenCV gives clipped and black values a weight too: compare where no frame is.
        bool unclipped = true;
        for (const cv::Mat& f : frames) unclipped &= f.at<cv::Vec3b>(y, x)[c] > 0 && f.at<cv::Vec3b>(y, x)[c] < 255;
        if (unclipped) {
          opencv_difference += std::abs(double(merged.at<cv::Vec3f>(y, x)[c]) / opencv.at<cv::Vec3f>(y, x)[c] - 1);
          ++compared;
        }
      }
  EXPECT_GT(checked, 0.6 * radiance.total() * 3);
  EXPECT_LT(mean_error / checked, 0.01);
  EXPECT_LT(worst, 0.10);  // 8-bit rounding where the best frame is dark
  // What MergeDebevec gives with the same response: it averages logs, with one hat weight per
  // pixel (the mean of its channels'), so it leans on mid-tones where this leans on the longest
  // exposure; both are within 8-bit rounding of each other.
  ASSERT_GT(compared, 0.2 * radiance.total() * 3);
  EXPECT_LT(opencv_difference / compared, 0.02);
  // One frame alone cannot: the single exposure clips the brightest decade and a half.
  const cv::Mat single = mergeBracket({frames[0], frames[0]}, {1.0, 1.0 + 1e-9}, ResponseCurve::fromGamma(2.2));
  EXPECT_LT(single.at<cv::Vec3f>(0, 399)[0], 0.05 * radiance.at<cv::Vec3f>(0, 399)[0]);
}

TEST(HdrBracket, PixelsNoFrameExposesKeepTheNearestBound) {
  cv::Mat radiance(1, 2, CV_32FC3);
  radiance.at<cv::Vec3f>(0, 0) = cv::Vec3f::all(1e4f);   // clipped even at the shortest exposure
  radiance.at<cv::Vec3f>(0, 1) = cv::Vec3f::all(1e-9f);  // black even at the longest
  const std::vector<double> exposures{1.0, 0.1};
  const cv::Mat merged = mergeBracket(bracketOf(radiance, exposures), exposures, ResponseCurve::fromGamma(2.2));
  EXPECT_NEAR(merged.at<cv::Vec3f>(0, 0)[1], 10.0, 1e-3);  // saturation at exposure 0.1
  EXPECT_NEAR(merged.at<cv::Vec3f>(0, 1)[1], 0.0, 1e-6);   // the long exposure's reading of 0
}

TEST(HdrBracket, RecoversAGammaCamerasResponse) {
  // A static scene of many radiances (smooth, so that the random sample sees all of them),
  // bracketed five times two stops apart, with a little noise.
  cv::Mat radiance(120, 160, CV_32FC3);
  for (int y = 0; y < radiance.rows; ++y)
    for (int x = 0; x < radiance.cols; ++x)
      for (int c = 0; c < 3; ++c)
        radiance.at<cv::Vec3f>(y, x)[c] =
            float(0.002 * std::pow(10.0, 3.5 * (x + 160.0 * (y % 7)) / (160.0 * 7) + 0.03 * c));
  const std::vector<double> exposures{4.0, 1.0, 0.25, 1.0 / 16, 1.0 / 64};
  std::vector<cv::Mat> frames = bracketOf(radiance, exposures);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 0.6);
  for (cv::Mat& f : frames)
    for (auto it = f.begin<cv::Vec3b>(); it != f.end<cv::Vec3b>(); ++it)
      for (int c = 0; c < 3; ++c) (*it)[c] = cv::saturate_cast<uchar>((*it)[c] + noise(rng));
  const ResponseCurve r = ResponseCurve::calibrate(frames, exposures);
  double worst = 0;
  for (int v = 30; v <= 245; ++v)
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(r.inverse[v][c] / std::pow(v / 255.0, 2.2) - 1));
  EXPECT_LT(worst, 0.10) << "recovered inverse response off a gamma-2.2 camera's by " << worst;
  for (int v = 1; v < 256; ++v) EXPECT_GE(r.inverse[v][1], r.inverse[v - 1][1]);
}

TEST(HdrBracket, ResponseFileRoundTripsAndBadFilesAreRefused) {
  const std::string path = testing::TempDir() + "response.txt";
  const ResponseCurve g = ResponseCurve::fromGamma(1.8);
  g.save(path);
  const ResponseCurve back = ResponseCurve::load(path);
  for (int v = 0; v < 256; ++v) EXPECT_FLOAT_EQ(back.inverse[v][2], g.inverse[v][2]);
  { std::ofstream(path) << "0\n0.5\n0.25\n"; }
  EXPECT_THROW(ResponseCurve::load(path), std::runtime_error);  // short and decreasing
  {
    std::ofstream out(path);
    for (int v = 0; v < 256; ++v) out << v / 255.0 << "\n";
  }
  EXPECT_NEAR(ResponseCurve::load(path).inverse[128][0], 128 / 255.0, 1e-6);  // one column: all channels
  EXPECT_THROW(ResponseCurve::load(path + ".missing"), std::runtime_error);
  // Negative exposures, or a curve that never rises (found by fuzz_response_curve): refused.
  {
    std::ofstream out(path);
    for (int v = 0; v < 256; ++v) out << (v - 1) / 255.0 << "\n";
  }
  EXPECT_THROW(ResponseCurve::load(path), std::runtime_error);
  {
    std::ofstream out(path);
    for (int v = 0; v < 256; ++v) out << "0\n";
  }
  EXPECT_THROW(ResponseCurve::load(path), std::runtime_error);
}

TEST(HdrBracket, ABallThatMovesBetweenFramesMergesToItsRadiance) {
  // A mirror ball reflecting a bright cap over a dim ambient, rendered at three positions.
  EnvironmentMap env;
  env.radiance.create(128, 256, CV_32FC3);
  for (int y = 0; y < env.radiance.rows; ++y)
    for (int x = 0; x < env.radiance.cols; ++x) {
      const Eigen::Vector3d d = latLongDirection((x + 0.5) / 256, (y + 0.5) / 128);
      env.radiance.at<cv::Vec3f>(y, x) = cv::Vec3f::all(d.z() > 0.9 ? 40.0f : 0.3f);
    }
  const std::vector<double> exposures{1.0, 1.0 / 8, 1.0 / 64};
  std::vector<cv::Mat> frames;
  std::vector<Circle> balls;
  for (int k = 0; k < 3; ++k) {
    MirrorBallView view;
    view.centre = Eigen::Vector2d(320 + 3.0 * k, 240 - 2.0 * k);
    view.radius_px = 100;
    view.R_env_camera << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // camera's -y (up in the image) is the map's +z
    frames.push_back(expose(renderMirrorBall(env, view), exposures[k]));
    balls.push_back(Circle{view.centre.x(), view.centre.y(), view.radius_px});
  }
  MirrorBallView still;
  still.centre = Eigen::Vector2d(320, 240);
  still.radius_px = 100;
  still.R_env_camera << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  const ProbeTable table = makeProbeTable(64);
  const ShCoefficients truth = estimateShLinear(cropBall(renderMirrorBall(env, still), balls[0], 64), table);
  const ShCoefficients merged =
      estimateShLinear(mergeBracketCrop(frames, exposures, balls, ResponseCurve::fromGamma(), 64), table);
  EXPECT_LT(worstCoefficientError(merged, truth), 0.02);
  // The brightest frame alone clips the cap.
  ShCoefficients single = estimateSh(cropBall(frames[0], balls[0], 64), table, Linearisation::inverseGamma());
  EXPECT_GT(worstCoefficientError(single, truth), 0.2);
}

TEST(HdrBracket, FindsHowFarTheSceneMovedBetweenExposures) {
  // A smooth scene over two decades, seen two stops apart, the second frame moved by (1.6, -0.7) px.
  auto scene = [](double x, double y) {
    return float(0.02 * std::pow(10.0, 1.0 + 0.6 * std::sin(x / 9.0) + 0.4 * std::cos(y / 7.0 + x / 23.0)));
  };
  const cv::Point2d moved(1.6, -0.7);
  cv::Mat first(160, 200, CV_32FC3), second(160, 200, CV_32FC3);
  for (int y = 0; y < 160; ++y)
    for (int x = 0; x < 200; ++x) {
      first.at<cv::Vec3f>(y, x) = cv::Vec3f::all(scene(x, y));
      second.at<cv::Vec3f>(y, x) = cv::Vec3f::all(scene(x - moved.x, y - moved.y));
    }
  int shared = 0;
  const cv::Point2d found = bracketShift(expose(first, 1.0), 1.0, expose(second, 0.25), 0.25,
                                         ResponseCurve::fromGamma(), cv::Rect(20, 20, 160, 120), &shared);
  EXPECT_GT(shared, 1000);
  EXPECT_NEAR(found.x, moved.x, 0.15);
  EXPECT_NEAR(found.y, moved.y, 0.15);
  // Frames that share no well-exposed pixel say nothing.
  EXPECT_EQ(bracketShift(expose(first, 1e3), 1e3, expose(second, 1e-6), 1e-6, ResponseCurve::fromGamma(),
                         cv::Rect(20, 20, 160, 120)),
            cv::Point2d(0, 0));
}

TEST(HdrBracket, FindsTheMoveBetweenNoisyExposuresFarApart) {
  // As a probe webcam brackets: 4.5 stops apart, read noise 0.4 % of full scale, 8 bits. The
  // frames share only the top of the longer one's range, where the shorter one is dark and
  // noisy; gradients taken from it had found half of this move.
  auto scene = [](double x, double y) {
    return float(0.05 * std::pow(10.0, 1.6 * std::exp(-(std::pow(x - 90, 2) + std::pow(y - 75, 2)) / 900.0) +
                                           0.5 * std::sin(x / 11.0) * std::cos(y / 13.0)));
  };
  const cv::Point2d moved(1.3, -0.9);
  const double ratio = std::pow(2.0, -4.5);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.004);
  cv::Mat longer(160, 200, CV_8UC3), shorter(160, 200, CV_8UC3);
  auto webcam = [&](double exposure) {
    const double v = std::clamp(exposure + noise(rng), 0.0, 1.0);
    return cv::Vec3b::all(cv::saturate_cast<uchar>(std::lround(255 * std::pow(v, 1 / 2.2))));
  };
  for (int y = 0; y < 160; ++y)
    for (int x = 0; x < 200; ++x) {
      longer.at<cv::Vec3b>(y, x) = webcam(scene(x, y));
      shorter.at<cv::Vec3b>(y, x) = webcam(ratio * scene(x - moved.x, y - moved.y));
    }
  int shared = 0;
  const cv::Point2d found =
      bracketShift(longer, 1.0, shorter, ratio, ResponseCurve::fromGamma(), cv::Rect(10, 10, 180, 140), &shared);
  EXPECT_GT(shared, 500);
  EXPECT_NEAR(found.x, moved.x, 0.1);
  EXPECT_NEAR(found.y, moved.y, 0.1);
  // Either order of the frames: the move from the first to the second.
  const cv::Point2d back =
      bracketShift(shorter, ratio, longer, 1.0, ResponseCurve::fromGamma(), cv::Rect(10, 10, 180, 140));
  EXPECT_NEAR(back.x, -moved.x, 0.1);
  EXPECT_NEAR(back.y, -moved.y, 0.1);
}

TEST(HdrBracket, BadBracketsAreRefusedWithAReason) {
  const cv::Mat grey(48, 64, CV_8UC3, cv::Scalar::all(100));
  EXPECT_NE(checkBracket({}, {}), "");
  EXPECT_NE(checkBracket({grey, grey}, {1.0, 1.0}).find("two different"), std::string::npos);
  EXPECT_NE(checkBracket({grey, grey}, {1.0, -1.0}).find("> 0"), std::string::npos);
  EXPECT_NE(checkBracket({grey, grey}, {1.0, 0.5}, 3).find("missing exposure"), std::string::npos);
  EXPECT_NE(checkBracket({grey, cv::Mat(10, 10, CV_8UC3)}, {1.0, 0.5}).find("size"), std::string::npos);
  EXPECT_NE(checkBracket({grey, cv::Mat(48, 64, CV_8UC1)}, {1.0, 0.5}).find("8-bit RGB"), std::string::npos);
  EXPECT_EQ(checkBracket({grey, grey}, {1.0, 0.5}, 2), "");

  ProbeEstimatorParams p;
  p.w = 32;
  p.bracket_size = 3;
  p.fixed_ball = Circle{32, 24, 20};
  ProbeEstimator estimator(p);
  std::string why;
  const cv::Mat white(48, 64, CV_8UC3, cv::Scalar::all(255)), black(48, 64, CV_8UC3, cv::Scalar::all(0));
  EXPECT_FALSE(estimator.updateBracket({white, white, white}, {1, 0.5, 0.25}, why));
  EXPECT_NE(why.find("saturated even at its shortest"), std::string::npos) << why;
  EXPECT_FALSE(estimator.updateBracket({black, black, black}, {1, 0.5, 0.25}, why));
  EXPECT_NE(why.find("too dark even at its longest"), std::string::npos) << why;
  EXPECT_FALSE(estimator.updateBracket({grey, grey}, {1, 0.5}, why));
  EXPECT_NE(why.find("missing exposure"), std::string::npos) << why;
  const auto ok = estimator.updateBracket({grey, grey, grey}, {1, 0.5, 0.25}, why);
  ASSERT_TRUE(ok) << why;
  // A uniform grey ball at 100 seen at three exposures (three radiances): their mean weighted by
  // exposure time squared.
  const double radiance = std::pow(100 / 255.0, 2.2) * (1 * 1 + 2 * 0.25 + 4 * 0.0625) / (1 + 0.25 + 0.0625);
  EXPECT_NEAR(ok->sh.rgb[0].y() / std::sqrt(4 * M_PI), radiance, 0.02 * radiance);
}
