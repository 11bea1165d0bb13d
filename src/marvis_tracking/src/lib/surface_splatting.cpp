#include "marvis_tracking/surface_splatting.hpp"

#include <algorithm>
#include <omp.h>
#include <limits>
#include <vector>
#include <stdexcept>

namespace marvis_tracking {

namespace {

// Where a point lands: the top-left of its 2 x 2 pixel centres and its depth; z = 0 when it is
// culled (outside the depth range, facing away or outside the window).
struct Landing {
  int u0, v0;
  float z;
};

}  // namespace

ModelView splatSurface(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                       const PinholeCameraf& K, const Eigen::Isometry3f& T, float z_min, float z_max,
                       const cv::Rect& window) {
  ModelView view;
  splatSurface(points, normals, K, T, z_min, z_max, window, view);
  return view;
}

void splatSurface(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                  const PinholeCameraf& K, const Eigen::Isometry3f& T, float z_min, float z_max,
                  const cv::Rect& window, ModelView& view) {
  if (points.size() != normals.size()) throw std::invalid_argument("splatSurface: points and normals differ in number");
  // Into the view's own memory when it has the size (fresh maps each frame cost page faults),
  // clearing only what the last producer wrote.
  const cv::Rect image(0, 0, K.width, K.height);
  const bool reused = reuseViewMaps(view, K.height, K.width);
  const cv::Rect stale = reused && !view.written.empty() ? (view.written & image) : image;
  clearViewMaps(view, stale);
  const cv::Rect area = window.empty() ? image : (window & image);
  view.written = area;  // empty: nothing written, and the next call clears everything
  if (area.empty()) return;

  const Eigen::Matrix3f R = T.linear();
  const Eigen::Vector3f t = T.translation();
  const int x_lo = area.x, x_hi = area.br().x - 1, y_lo = area.y, y_hi = area.br().y - 1;
  // Projection, the bulk of the work, in parallel; the depth test after it in the points'
  // order, so that the nearest point wins a pixel and the first of equals, as one loop would.
  // Scratch kept between calls; the caller's, by reference (a thread_local named inside the
  // parallel loops would be each worker's own).
  thread_local std::vector<Landing> scratch_landings;
  thread_local std::vector<int> scratch_winner;
  std::vector<Landing>& landings = scratch_landings;
  std::vector<int>& winner = scratch_winner;
  landings.resize(points.size());
  const int n = int(points.size());
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Landing& l = landings[std::size_t(i)];
    l.z = 0;
    const Eigen::Vector3f pc = R * points[std::size_t(i)] + t;
    if (!(pc.z() >= z_min && pc.z() <= z_max)) continue;
    if ((R * normals[std::size_t(i)]).dot(pc) >= 0) continue;  // facing away from the camera
    const float inv_z = 1.f / pc.z();
    const float u = K.fx * pc.x() * inv_z + K.cx, v = K.fy * pc.y() * inv_z + K.cy;
    // The 2 x 2 pixel centres (integers) around (u, v).
    const float uf = std::floor(u), vf = std::floor(v);
    if (!(uf >= x_lo - 1 && uf <= x_hi && vf >= y_lo - 1 && vf <= y_hi)) continue;
    l = Landing{int(uf), int(vf), pc.z()};
  }
  // Depth test into the depth map itself (0: empty), remembering which point won a pixel. Each
  // thread takes a band of the window's rows and reads every landing in the points' order, so
  // each pixel is tested by one thread, in the order one loop would test it.
  winner.resize(std::size_t(K.width) * std::size_t(K.height));
#pragma omp parallel
  {
    const int threads = omp_get_num_threads(), rows = y_hi - y_lo + 1;
    const int band_lo = y_lo + rows * omp_get_thread_num() / threads;
    const int band_hi = y_lo + rows * (omp_get_thread_num() + 1) / threads - 1;
    for (int y = band_lo; y <= band_hi; ++y)  // only the window's pixels are read
      std::fill_n(winner.data() + std::size_t(y) * std::size_t(K.width) + x_lo, x_hi - x_lo + 1, -1);
    for (int i = 0; i < n; ++i) {
      const Landing& l = landings[std::size_t(i)];
      if (l.z == 0 || l.v0 + 1 < band_lo || l.v0 > band_hi) continue;  // culled, or another band's
      for (int y = std::max(l.v0, band_lo); y <= std::min(l.v0 + 1, band_hi); ++y) {
        float* depth = view.depth.ptr<float>(y);
        int* win = winner.data() + std::size_t(y) * std::size_t(K.width);
        for (int x = std::max(l.u0, x_lo); x <= std::min(l.u0 + 1, x_hi); ++x)
          if (depth[x] == 0 || l.z < depth[x]) {
            depth[x] = l.z;
            win[x] = i;
          }
      }
    }
  }
#pragma omp parallel for schedule(static)
  for (int y = y_lo; y <= y_hi; ++y) {
    const int* win = winner.data() + std::size_t(y) * std::size_t(K.width);
    cv::Vec3f* vert = view.vertices.ptr<cv::Vec3f>(y);
    cv::Vec3f* norm = view.normals.ptr<cv::Vec3f>(y);
    for (int x = x_lo; x <= x_hi; ++x) {
      if (win[x] < 0) continue;
      const Eigen::Vector3f pc = R * points[std::size_t(win[x])] + t, nc = R * normals[std::size_t(win[x])];
      vert[x] = cv::Vec3f(pc.x(), pc.y(), pc.z());
      norm[x] = cv::Vec3f(nc.x(), nc.y(), nc.z());
    }
  }
}

}  // namespace marvis_tracking
