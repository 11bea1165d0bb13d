#include "marvis_tracking/surface_splatting.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace marvis_tracking {

ModelView splatSurface(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                       const PinholeCameraf& K, const Eigen::Isometry3f& T, float z_min, float z_max,
                       const cv::Rect& window) {
  if (points.size() != normals.size()) throw std::invalid_argument("splatSurface: points and normals differ in number");
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  ModelView view;
  view.vertices.create(K.height, K.width, CV_32FC3);
  view.vertices.setTo(cv::Scalar::all(kNaN));
  view.normals.create(K.height, K.width, CV_32FC3);
  view.normals.setTo(cv::Scalar::all(kNaN));
  view.depth.create(K.height, K.width, CV_32FC1);
  view.depth.setTo(cv::Scalar(0));
  const cv::Rect image(0, 0, K.width, K.height);
  const cv::Rect area = window.empty() ? image : (window & image);
  if (area.empty()) return view;

  // Depth test into the depth map itself (0: empty), remembering which point won a pixel.
  std::vector<int> winner(std::size_t(K.width) * K.height, -1);
  const Eigen::Matrix3f R = T.linear();
  const Eigen::Vector3f t = T.translation();
  const int x_lo = area.x, x_hi = area.br().x - 1, y_lo = area.y, y_hi = area.br().y - 1;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f pc = R * points[i] + t;
    if (!(pc.z() >= z_min && pc.z() <= z_max)) continue;
    if ((R * normals[i]).dot(pc) >= 0) continue;  // facing away from the camera
    const float inv_z = 1.f / pc.z();
    const float u = K.fx * pc.x() * inv_z + K.cx, v = K.fy * pc.y() * inv_z + K.cy;
    // The 2 x 2 pixel centres (integers) around (u, v).
    const float uf = std::floor(u), vf = std::floor(v);
    if (!(uf >= x_lo - 1 && uf <= x_hi && vf >= y_lo - 1 && vf <= y_hi)) continue;
    const int u0 = int(uf), v0 = int(vf);
    for (int y = std::max(v0, y_lo); y <= std::min(v0 + 1, y_hi); ++y) {
      float* depth = view.depth.ptr<float>(y);
      int* win = winner.data() + std::size_t(y) * K.width;
      for (int x = std::max(u0, x_lo); x <= std::min(u0 + 1, x_hi); ++x)
        if (depth[x] == 0 || pc.z() < depth[x]) {
          depth[x] = pc.z();
          win[x] = int(i);
        }
    }
  }
  for (int y = y_lo; y <= y_hi; ++y) {
    const int* win = winner.data() + std::size_t(y) * K.width;
    cv::Vec3f* vert = view.vertices.ptr<cv::Vec3f>(y);
    cv::Vec3f* norm = view.normals.ptr<cv::Vec3f>(y);
    for (int x = x_lo; x <= x_hi; ++x) {
      if (win[x] < 0) continue;
      const Eigen::Vector3f pc = R * points[std::size_t(win[x])] + t, nc = R * normals[std::size_t(win[x])];
      vert[x] = cv::Vec3f(pc.x(), pc.y(), pc.z());
      norm[x] = cv::Vec3f(nc.x(), nc.y(), nc.z());
    }
  }
  return view;
}

}  // namespace marvis_tracking
