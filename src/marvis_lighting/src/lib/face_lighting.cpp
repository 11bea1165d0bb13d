#include "marvis_lighting/face_lighting.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace marvis_lighting {
namespace {

// Cosine-lobe convolution per band (Ramamoorthi & Hanrahan): E_lm = A_l L_lm.
constexpr double kLobe[kShCount] = {M_PI,     2 * M_PI / 3, 2 * M_PI / 3, 2 * M_PI / 3, M_PI / 4,
                                    M_PI / 4, M_PI / 4,     M_PI / 4,     M_PI / 4};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

cv::Mat normalsFromDepth(const cv::Mat& depth_m, double fx, double fy, double cx, double cy, double max_step) {
  if (depth_m.type() != CV_32FC1) throw std::invalid_argument("normalsFromDepth: expected CV_32FC1 metres");
  cv::Mat normals(depth_m.size(), CV_32FC3, cv::Scalar::all(0));
  auto point = [&](int x, int y) {
    const float z = depth_m.at<float>(y, x);
    return Eigen::Vector3f(float((x - cx) / fx) * z, float((y - cy) / fy) * z, z);
  };
  for (int y = 1; y + 1 < depth_m.rows; ++y)
    for (int x = 1; x + 1 < depth_m.cols; ++x) {
      const float z = depth_m.at<float>(y, x), l = depth_m.at<float>(y, x - 1), r = depth_m.at<float>(y, x + 1),
                  u = depth_m.at<float>(y - 1, x), d = depth_m.at<float>(y + 1, x);
      if (!(z > 0 && l > 0 && r > 0 && u > 0 && d > 0) || !std::isfinite(z)) continue;
      if (std::abs(r - l) > 2 * max_step || std::abs(d - u) > 2 * max_step) continue;
      Eigen::Vector3f n = (point(x + 1, y) - point(x - 1, y)).cross(point(x, y + 1) - point(x, y - 1));
      if (!(n.norm() > 0)) continue;
      n.normalize();
      if (n.dot(point(x, y)) > 0) n = -n;  // towards the camera
      normals.at<cv::Vec3f>(y, x) = cv::Vec3f(n.x(), n.y(), n.z());
    }
  return normals;
}

std::vector<FaceSample> faceSamples(const cv::Mat& rgb8, const cv::Mat& normals, const cv::Mat& mask, double fx,
                                    double fy, double cx, double cy, const FaceLightingParams& p) {
  if (rgb8.type() != CV_8UC3 || normals.type() != CV_32FC3 || rgb8.size() != normals.size())
    throw std::invalid_argument("faceSamples: expected an 8-bit RGB image and CV_32FC3 normals of one size");
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != rgb8.size()))
    throw std::invalid_argument("faceSamples: the mask must be CV_8UC1 of the image's size");
  float to_linear[256];
  for (int v = 0; v < 256; ++v) to_linear[v] = float(std::pow(v / 255.0, p.gamma));
  std::vector<FaceSample> out;
  const int step = std::max(1, p.stride);
  for (int y = 0; y < rgb8.rows; y += step)
    for (int x = 0; x < rgb8.cols; x += step) {
      if (!mask.empty() && !mask.at<uchar>(y, x)) continue;
      const cv::Vec3f& n = normals.at<cv::Vec3f>(y, x);
      if (n[0] == 0 && n[1] == 0 && n[2] == 0) continue;
      const Eigen::Vector3f ray = Eigen::Vector3f(float((x - cx) / fx), float((y - cy) / fy), 1.0f).normalized();
      const Eigen::Vector3f normal(n[0], n[1], n[2]);
      if (-normal.dot(ray) < p.min_facing) continue;  // grazing: its normal and value are least sure
      const cv::Vec3b& c = rgb8.at<cv::Vec3b>(y, x);
      const int lo = std::min({c[0], c[1], c[2]}), hi = std::max({c[0], c[1], c[2]});
      if (lo < p.min_value || hi > p.max_value) continue;
      out.push_back({normal, ray, Eigen::Vector3f(to_linear[c[0]], to_linear[c[1]], to_linear[c[2]])});
    }
  return out;
}

std::optional<ShCoefficients> estimateShFromFace(const std::vector<FaceSample>& samples, const FaceLightingParams& p,
                                                 std::string& why, FaceLightingFit* fit) {
  const int n = int(samples.size());
  if (n < p.min_samples) {
    why = "too few face pixels to estimate the lighting (" + std::to_string(n) + ", need " +
          std::to_string(p.min_samples) + ")";
    return std::nullopt;
  }
  if (!(p.exposure > 0) || !(p.albedo.minCoeff() > 0)) {
    why = "face lighting needs a positive exposure and skin albedo";
    return std::nullopt;
  }
  // value_c / albedo_c = sum_i [exposure A_i Y_i(n) / pi] L_ci.
  Eigen::MatrixXd A(n, kShCount), b(n, 3);
  for (int s = 0; s < n; ++s) {
    const auto y = shBasis(samples[s].normal.cast<double>());
    for (int i = 0; i < kShCount; ++i) A(s, i) = p.exposure * kLobe[i] * y[i] / M_PI;
    for (int c = 0; c < 3; ++c) b(s, c) = samples[s].rgb[c] / p.albedo[c];
  }
  const Eigen::Vector3d lum(0.2126, 0.7152, 0.0722);
  Eigen::VectorXd w = Eigen::VectorXd::Ones(n);
  Eigen::MatrixXd x(kShCount, 3);
  double scale = 0;
  for (int round = 0; round <= p.iterations; ++round) {
    const Eigen::MatrixXd Aw = A.array().colwise() * w.array();
    Eigen::MatrixXd normal = Aw.transpose() * A;
    const double mean_diagonal = normal.trace() / kShCount;
    for (int i = 0; i < kShCount; ++i) normal(i, i) += (i < 4 ? p.ridge : p.band2_ridge) * mean_diagonal;
    const Eigen::LDLT<Eigen::MatrixXd> solver(normal);
    if (solver.info() != Eigen::Success) {
      why = "face lighting: the fit is degenerate";
      return std::nullopt;
    }
    x = solver.solve(Aw.transpose() * b);
    if (round == p.iterations) break;
    // Tukey's biweight on the grey residual, scaled by its MAD: highlights (far above) and
    // hair or shadowed pixels (far below) stop pulling.
    const Eigen::VectorXd residual = (b - A * x) * lum;
    std::vector<double> absolute(n);
    for (int s = 0; s < n; ++s) absolute[s] = std::abs(residual[s]);
    scale = std::max(1e-9, 1.4826 * median(absolute));
    for (int s = 0; s < n; ++s) {
      const double u = residual[s] / (4.685 * scale);
      w[s] = std::abs(u) < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
    }
  }
  ShCoefficients sh;
  for (int i = 0; i < kShCount; ++i) sh.rgb[i] = Eigen::Vector3d(x(i, 0), x(i, 1), x(i, 2));
  if (fit) {
    const Eigen::VectorXd residual = (b - A * x) * lum;
    fit->samples = n;
    fit->inliers = 0;
    double sum = 0;
    for (int s = 0; s < n; ++s)
      if (w[s] > 0.5) ++fit->inliers, sum += residual[s] * residual[s];
    fit->rms = fit->inliers ? std::sqrt(sum / fit->inliers) : 0;
  }
  return sh;
}

}  // namespace marvis_lighting
