#include "marvis_lighting/probe_estimator.hpp"

#include <algorithm>
#include <cmath>

namespace marvis_lighting {

ProbeEstimator::ProbeEstimator(const ProbeEstimatorParams& params)
    : params_(params),
      table_(makeProbeTable(params.w, params.mapping)),
      response_(params.response_curve.empty() ? ResponseCurve::fromGamma(params.gamma)
                                              : ResponseCurve::load(params.response_curve)),
      detector_([&] {
        BallDetectorParams p;
        p.gamma = params.gamma;
        return p;
      }()) {
  if (params.smoothing < 0 || params.smoothing >= 1) throw std::invalid_argument("smoothing must lie in [0, 1)");
  setResponse(response_);
}

void ProbeEstimator::setResponse(const ResponseCurve& response) {
  response_ = response;
  for (int v = 0; v < 256; ++v)
    linearisation_.table[v] = (response.inverse[v][0] + response.inverse[v][1] + response.inverse[v][2]) / 3;
}

const ProbeTable& ProbeEstimator::tableFor(const Circle& ball) {
  if (!params_.camera || params_.mapping != ProbeMapping::kMirrorBall) return table_;
  const double tol = params_.retable_px;
  if (!table_ball_ || std::abs(ball.x - table_ball_->x) > tol || std::abs(ball.y - table_ball_->y) > tol ||
      std::abs(ball.radius - table_ball_->radius) > tol) {
    table_ = makePerspectiveProbeTable(params_.w, *params_.camera, ball);
    table_ball_ = ball;
  }
  return table_;
}

void ProbeEstimator::reset() {
  smoothed_.reset();
  detector_.reset();
}

std::optional<ProbeEstimate> ProbeEstimator::update(const cv::Mat& rgb, std::string& why) {
  if (rgb.empty() || rgb.type() != CV_8UC3) {
    why = "expected an 8-bit 3-channel image";
    return std::nullopt;
  }
  const std::optional<Circle> ball = params_.fixed_ball ? params_.fixed_ball : detector_.detect(rgb);
  if (!ball) {
    why = "no mirror ball found";
    return std::nullopt;
  }
  const cv::Mat crop = cropBall(rgb, *ball, params_.w);
  const ProbeTable& table = tableFor(*ball);
  // Unusable exposures: (nearly) all saturated or all black inside the ball.
  double saturated = 0, mean = 0;
  exposureStats(crop, table, saturated, mean);
  if (saturated > params_.max_saturated) {
    why = "light probe saturated (" + std::to_string(int(100 * saturated)) + " % of the ball at 255)";
    return std::nullopt;
  }
  if (mean < params_.min_mean) {
    why = "light probe too dark (mean linear value " + std::to_string(mean) + ")";
    return std::nullopt;
  }
  return finish(estimateSh(crop, table, linearisation_), *ball);
}

void ProbeEstimator::exposureStats(const cv::Mat& crop, const ProbeTable& table, double& saturated,
                                   double& mean) const {
  int at_255 = 0;
  mean = 0;
  for (std::size_t n = 0; n < table.pixels.size(); ++n) {
    const cv::Vec3b& p = crop.at<cv::Vec3b>(table.pixels[n] / table.w, table.pixels[n] % table.w);
    at_255 += (p[0] == 255 && p[1] == 255 && p[2] == 255);
    mean += linearisation_.table[p[1]];
  }
  saturated = double(at_255) / table.pixels.size();
  mean /= table.pixels.size();
}

ProbeEstimate ProbeEstimator::finish(ShCoefficients sh, const Circle& ball) {
  if (smoothed_ && params_.smoothing > 0)
    for (int i = 0; i < kShCount; ++i)
      sh.rgb[i] = params_.smoothing * smoothed_->rgb[i] + (1 - params_.smoothing) * sh.rgb[i];
  smoothed_ = sh;
  return ProbeEstimate{sh, dominantLight(sh), ball};
}

std::optional<ProbeEstimate> ProbeEstimator::updateBracket(const std::vector<cv::Mat>& frames,
                                                           const std::vector<double>& exposures, std::string& why) {
  why = checkBracket(frames, exposures, params_.bracket_size);
  if (!why.empty()) return std::nullopt;
  const auto shortest = std::min_element(exposures.begin(), exposures.end()) - exposures.begin();
  const auto longest = std::max_element(exposures.begin(), exposures.end()) - exposures.begin();
  // The ball is found in the longest exposure, the one that shows the wall around it. A shorter
  // one shows neither the wall nor the rim, so each is placed from the next longer one by the
  // reflections both expose (bracketShift): a ball that moves during the bracket is followed.
  std::optional<Circle> found = params_.fixed_ball ? params_.fixed_ball : detector_.detect(frames[longest]);
  if (!found) {
    why = "no mirror ball found in the bracket's longest exposure";
    return std::nullopt;
  }
  std::vector<std::size_t> order(frames.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return exposures[a] > exposures[b]; });
  std::vector<Circle> balls(frames.size(), *found);
  for (std::size_t n = 1; n < order.size() && !params_.fixed_ball; ++n) {
    const Circle& previous = balls[order[n - 1]];
    const cv::Rect around(int(previous.x - 1.05 * previous.radius), int(previous.y - 1.05 * previous.radius),
                          int(2.1 * previous.radius) + 1, int(2.1 * previous.radius) + 1);
    const cv::Point2d moved = bracketShift(frames[order[n - 1]], exposures[order[n - 1]], frames[order[n]],
                                           exposures[order[n]], response_, around);
    balls[order[n]] = Circle{previous.x + moved.x, previous.y + moved.y, previous.radius};
  }
  const Circle mean_ball = meanBall(balls);
  const ProbeTable& table = tableFor(mean_ball);
  double saturated = 0, mean = 0;
  exposureStats(cropBall(frames[shortest], balls[shortest], params_.w), table, saturated, mean);
  if (saturated > params_.max_saturated) {
    why = "bracket saturated even at its shortest exposure (" + std::to_string(int(100 * saturated)) +
          " % of the ball at 255)";
    return std::nullopt;
  }
  exposureStats(cropBall(frames[longest], balls[longest], params_.w), table, saturated, mean);
  if (mean < params_.min_mean) {
    why = "bracket too dark even at its longest exposure (mean linear value " + std::to_string(mean) + ")";
    return std::nullopt;
  }
  const cv::Mat radiance = mergeBracketCrop(frames, exposures, balls, response_, params_.w);
  ProbeEstimate estimate = finish(estimateShLinear(radiance, table), mean_ball);
  estimate.bracket_balls = balls;
  return estimate;
}

cv::Mat renderShadedSphere(const ProbeEstimate& e, int size, double exposure) {
  cv::Mat out(size, size, CV_8UC3, cv::Scalar::all(0));
  const Eigen::Vector3d albedo(0.8, 0.8, 0.8), to_eye(0, 0, -1);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const double a = 2.0 * (x + 0.5) / size - 1, b = 2.0 * (y + 0.5) / size - 1;
      if (a * a + b * b > 1) continue;
      const Eigen::Vector3d n(a, b, -std::sqrt(1 - a * a - b * b));  // facing the camera
      const Eigen::Vector3d c = shade(e.sh, e.light, albedo, n, to_eye) * exposure;
      for (int k = 0; k < 3; ++k)
        out.at<cv::Vec3b>(y, x)[k] = cv::saturate_cast<uchar>(255.0 * std::pow(std::clamp(c[k], 0.0, 1.0), 1 / 2.2));
    }
  return out;
}

}  // namespace marvis_lighting
