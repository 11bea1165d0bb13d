#include "marvis_render/compositing.hpp"

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace marvis_render {
namespace {

bool valid(float z) { return z > 0 && std::isfinite(z); }

// Kinect v1 depth noise (Nguyen 2012), metres at depth z.
double kinectSigma(double z) { return 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4); }

cv::Mat ellipse(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
}

void requireSize(const cv::Mat& m, const cv::Size& size, int type, const char* what, const char* type_name) {
  if (m.empty()) return;
  if (m.size() != size)
    throw std::invalid_argument(std::string("compositing: ") + what + " is " + std::to_string(m.cols) + "x" +
                                std::to_string(m.rows) + ", the colour image " + std::to_string(size.width) + "x" +
                                std::to_string(size.height));
  if (m.type() != type) throw std::invalid_argument(std::string("compositing: ") + what + " must be " + type_name);
}

void validate(const CompositingFrame& f, const CompositingParams& p) {
  if (f.colour.empty() || f.colour.type() != CV_8UC3)
    throw std::invalid_argument("compositing: the colour image must be CV_8UC3 RGB");
  const cv::Size size = f.colour.size();
  requireSize(f.volume, size, CV_8UC4, "the volume image", "CV_8UC4 RGBA");
  requireSize(f.volume_depth, size, CV_32FC1, "the volume depth", "CV_32FC1 (m)");
  requireSize(f.reference_depth, size, CV_32FC1, "the reference depth", "CV_32FC1 (m)");
  if (!f.live_depth.empty() && f.live_depth.type() != CV_32FC1 && f.live_depth.type() != CV_16UC1)
    throw std::invalid_argument("compositing: the live depth must be CV_32FC1 (m) or CV_16UC1 (mm)");
  requireSize(f.live_depth, size, f.live_depth.type(), "the live depth", "");
  requireSize(f.background, size, CV_8UC3, "the background", "CV_8UC3 RGB");
  requireSize(f.subtraction, size, CV_8UC1, "the subtraction mask", "CV_8UC1");
  const bool vb = p.technique == Technique::VisibleBackgroundCt || p.technique == Technique::VisibleBackgroundMri;
  if (vb && f.background.empty())
    throw std::invalid_argument(std::string("compositing: ") + techniqueName(p.technique) +
                                " needs the background image (none captured yet)");
  if (p.technique == Technique::VisibleBackgroundMri && f.subtraction.empty())
    throw std::invalid_argument("compositing: visible_background_mri needs the clipped model's subtraction mask");
}

// Grey of the volume image as the seed's frame buffer holds it (associated colour over black),
// in [0, 1].
void volumeGrey(const cv::Mat& rgba8, cv::Mat& grey) {
  grey.create(rgba8.size(), CV_32FC1);
  for (int v = 0; v < rgba8.rows; ++v) {
    const cv::Vec4b* s = rgba8.ptr<cv::Vec4b>(v);
    float* g = grey.ptr<float>(v);
    for (int u = 0; u < rgba8.cols; ++u)
      g[u] = (0.299f * s[u][0] + 0.587f * s[u][1] + 0.114f * s[u][2]) * s[u][3] * (1.0f / (255.0f * 255.0f));
  }
}

cv::Mat toMetres(const cv::Mat& depth) {
  if (depth.type() == CV_32FC1) return depth;
  cv::Mat m;
  depth.convertTo(m, CV_32FC1, 0.001);
  return m;
}

Eigen::Vector3d backProject(const PinholeCamera& c, double u, double v, double z) {
  return Eigen::Vector3d((u - c.cx) / c.fx * z, (v - c.cy) / c.fy * z, z);
}

// The patient's skin as CAM shapes it and as an occluder must be in front of it: the model's
// depth, and where the model has none (a hole, the edge of what was reconstructed) the depth of
// the volume drawn there; 0 where neither. Empty when both are.
cv::Mat skinDepth(const cv::Mat& reference_depth, const cv::Mat& volume_depth) {
  if (reference_depth.empty() && volume_depth.empty()) return cv::Mat();
  const cv::Size size = reference_depth.empty() ? volume_depth.size() : reference_depth.size();
  cv::Mat s(size, CV_32FC1, cv::Scalar(0));
  for (int v = 0; v < s.rows; ++v) {
    float* o = s.ptr<float>(v);
    const float* r = reference_depth.empty() ? nullptr : reference_depth.ptr<float>(v);
    const float* d = volume_depth.empty() ? nullptr : volume_depth.ptr<float>(v);
    for (int u = 0; u < s.cols; ++u) o[u] = r && valid(r[u]) ? r[u] : d && valid(d[u]) ? d[u] : 0.0f;
  }
  return s;
}

// The skin point on the principal point's ray, or the one nearest to it in the image.
std::optional<Eigen::Vector3d> lineOfSightFocus(const cv::Mat& surface, const PinholeCamera& c) {
  const int u0 = std::clamp(int(std::lround(c.cx)), 0, surface.cols - 1);
  const int v0 = std::clamp(int(std::lround(c.cy)), 0, surface.rows - 1);
  if (valid(surface.at<float>(v0, u0))) return backProject(c, u0, v0, surface.at<float>(v0, u0));
  long best = -1;
  int bu = 0, bv = 0;
  for (int v = 0; v < surface.rows; ++v) {
    const float* s = surface.ptr<float>(v);
    for (int u = 0; u < surface.cols; ++u) {
      if (!valid(s[u])) continue;
      const long d2 = long(u - u0) * (u - u0) + long(v - v0) * (v - v0);
      if (best < 0 || d2 < best) best = d2, bu = u, bv = v;
    }
  }
  if (best < 0) return std::nullopt;
  return backProject(c, bu, bv, surface.at<float>(bv, bu));
}

// Unit normals (towards the camera) of a depth image from central differences over `step`
// pixels; NaN where a difference leaves the surface (a neighbour without depth or > 5 % away).
cv::Mat surfaceNormals(const cv::Mat& depth, const PinholeCamera& c, int step) {
  cv::Mat normals(depth.size(), CV_32FC3, cv::Scalar::all(std::nanf("")));
  auto smooth = [](float a, float b) { return valid(a) && valid(b) && std::abs(a - b) < 0.05f * std::min(a, b); };
  for (int v = step; v < depth.rows - step; ++v)
    for (int u = step; u < depth.cols - step; ++u) {
      const float z = depth.at<float>(v, u);
      if (!valid(z)) continue;
      const float zl = depth.at<float>(v, u - step), zr = depth.at<float>(v, u + step);
      const float zu = depth.at<float>(v - step, u), zd = depth.at<float>(v + step, u);
      if (!smooth(z, zl) || !smooth(z, zr) || !smooth(z, zu) || !smooth(z, zd)) continue;
      const Eigen::Vector3d du = backProject(c, u + step, v, zr) - backProject(c, u - step, v, zl);
      const Eigen::Vector3d dv = backProject(c, u, v + step, zd) - backProject(c, u, v - step, zu);
      Eigen::Vector3d n = dv.cross(du);
      if (n.z() > 0) n = -n;  // towards the camera
      const double len = n.norm();
      if (!(len > 0)) continue;
      n /= len;
      normals.at<cv::Vec3f>(v, u) = cv::Vec3f(float(n.x()), float(n.y()), float(n.z()));
    }
  return normals;
}

cv::Rect nonZeroBounds(const cv::Mat& mask8, int margin) {
  std::vector<cv::Point> points;
  cv::findNonZero(mask8, points);
  if (points.empty()) return cv::Rect();
  cv::Rect r = cv::boundingRect(points);
  r.x -= margin, r.y -= margin, r.width += 2 * margin, r.height += 2 * margin;
  return r & cv::Rect(0, 0, mask8.cols, mask8.rows);
}

// The shift of `before` that best matches `after` (pixels; the least absolute difference of
// their area-averaged images, at a quarter of the resolution within max_shift_px, then refined
// at half of it): the occluder's motion from one depth frame to the next. Only pixels inside
// `region` at both ends of the shift count: where the masks are cut by the edge of the model
// they change their shape as they move (so the centroids would not do either).
cv::Point matchShift(const cv::Mat& b, const cv::Mat& a, const cv::Mat& valid, cv::Point centre, int range) {
  cv::Point best = centre;
  double best_cost = -1;
  for (int dy = centre.y - range; dy <= centre.y + range; ++dy)
    for (int dx = centre.x - range; dx <= centre.x + range; ++dx) {
      long diff = 0, count = 0;
      for (int v = std::max(0, dy); v < std::min(b.rows, b.rows + dy); ++v) {
        const uchar* br = b.ptr<uchar>(v - dy) - dx;
        const uchar* vb = valid.ptr<uchar>(v - dy) - dx;
        const uchar* ar = a.ptr<uchar>(v);
        const uchar* va = valid.ptr<uchar>(v);
        for (int u = std::max(0, dx); u < std::min(b.cols, b.cols + dx); ++u) {
          const int both = vb[u] & va[u];  // 1 where both ends are inside
          diff += both * std::abs(int(br[u]) - int(ar[u]));
          count += both;
        }
      }
      if (count == 0) continue;
      const double cost = double(diff) / double(count);
      const bool nearer = std::abs(dx) + std::abs(dy) < std::abs(best.x) + std::abs(best.y);
      if (best_cost < 0 || cost < best_cost || (cost == best_cost && nearer))
        best_cost = cost, best = cv::Point(dx, dy);
    }
  return best;
}

cv::Point2d maskMotion(const cv::Mat& before, const cv::Mat& after, const cv::Mat& region, const cv::Rect& roi,
                       int max_shift_px) {
  cv::Mat b2, a2, r2, b4, a4, r4;
  const cv::Mat inside = region.empty() ? cv::Mat(before.size(), CV_8UC1, cv::Scalar(255)) : region;
  cv::resize(before(roi), b2, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(after(roi), a2, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(inside(roi), r2, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(b2, b4, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(a2, a4, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::resize(r2, r4, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::threshold(r2, r2, 254, 1, cv::THRESH_BINARY);  // wholly inside
  cv::threshold(r4, r4, 254, 1, cv::THRESH_BINARY);
  const cv::Point coarse = matchShift(b4, a4, r4, cv::Point(0, 0), max_shift_px / 4);
  const cv::Point fine = matchShift(b2, a2, r2, coarse * 2, 2);
  return cv::Point2d(fine.x * 2, fine.y * 2);
}

}  // namespace

Technique techniqueFromName(const std::string& name) {
  if (name == "blend") return Technique::Blend;
  if (name == "cam") return Technique::Cam;
  if (name == "smooth_contours") return Technique::SmoothContours;
  if (name == "visible_background_ct") return Technique::VisibleBackgroundCt;
  if (name == "visible_background_mri") return Technique::VisibleBackgroundMri;
  throw std::invalid_argument("unknown compositing technique '" + name +
                              "' (blend, cam, smooth_contours, visible_background_ct, visible_background_mri)");
}

const char* techniqueName(Technique t) {
  switch (t) {
    case Technique::Blend:
      return "blend";
    case Technique::Cam:
      return "cam";
    case Technique::SmoothContours:
      return "smooth_contours";
    case Technique::VisibleBackgroundCt:
      return "visible_background_ct";
    case Technique::VisibleBackgroundMri:
      return "visible_background_mri";
  }
  return "?";
}

namespace {

// smoothContourAlpha of the volume image's grey (volumeGrey).
cv::Mat smoothContourAlphaOfGrey(const cv::Mat& grey, const SmoothContourParams& p) {
  if (p.order < 1 || !(p.sigma_px > 0)) throw std::invalid_argument("smoothContourAlpha: order >= 1 and sigma > 0");
  cv::Mat binary;
  cv::threshold(grey, binary, p.threshold, 1.0, cv::THRESH_BINARY);
  cv::Mat alpha(grey.size(), CV_32FC1, cv::Scalar(0));
  cv::Mat binary8;
  binary.convertTo(binary8, CV_8UC1, 255);
  // The blur reaches about 4 effective sigmas: only the contour's neighbourhood is worked on.
  const double sigma_eff = p.sigma_px * std::sqrt(double(p.order));
  cv::Mat edge_region;
  cv::morphologyEx(binary8, edge_region, cv::MORPH_GRADIENT, cv::Mat());
  const cv::Rect roi = nonZeroBounds(edge_region, int(std::ceil(4 * sigma_eff)) + 2);
  if (roi.empty()) return alpha;
  cv::Mat gx, gy;
  cv::Sobel(binary(roi), gx, CV_32F, 1, 0, 3, 1, 0, cv::BORDER_REPLICATE);
  cv::Sobel(binary(roi), gy, CV_32F, 0, 1, 3, 1, 0, cv::BORDER_REPLICATE);
  cv::Mat edges = cv::abs(gx) + cv::abs(gy);
  cv::threshold(edges, edges, 1e-6, 1.0, cv::THRESH_BINARY);  // the contour: 1, two pixels wide
  const int k = 2 * int(std::ceil(3 * p.sigma_px)) + 1;
  for (int i = 0; i < p.order; ++i)
    cv::GaussianBlur(edges, edges, cv::Size(k, k), p.sigma_px, p.sigma_px, cv::BORDER_REPLICATE);
  // A straight two-pixel contour blurred to sigma_eff peaks at 2 / (sqrt(2 pi) sigma_eff).
  edges *= std::sqrt(2 * M_PI) * sigma_eff / 2.0;
  cv::min(edges, 1.0, edges);
  edges.copyTo(alpha(roi));
  return alpha;
}

}  // namespace

cv::Mat smoothContourAlpha(const cv::Mat& volume_rgba8, const SmoothContourParams& p) {
  if (volume_rgba8.type() != CV_8UC4) throw std::invalid_argument("smoothContourAlpha: needs a CV_8UC4 image");
  cv::Mat grey;
  volumeGrey(volume_rgba8, grey);
  return smoothContourAlphaOfGrey(grey, p);
}

namespace {

// Curvature of a depth image's surface from its normals (surfaceNormals with the same step).
cv::Mat curvatureFromNormals(const cv::Mat& depth_m, const cv::Mat& normals, const PinholeCamera& c, int step) {
  cv::Mat curvature(depth_m.size(), CV_32FC1, cv::Scalar(0));
  for (int v = 2 * step; v < depth_m.rows - 2 * step; ++v)
    for (int u = 2 * step; u < depth_m.cols - 2 * step; ++u) {
      const cv::Vec3f &nl = normals.at<cv::Vec3f>(v, u - step), &nr = normals.at<cv::Vec3f>(v, u + step);
      const cv::Vec3f &nu = normals.at<cv::Vec3f>(v - step, u), &nd = normals.at<cv::Vec3f>(v + step, u);
      if (!std::isfinite(nl[0]) || !std::isfinite(nr[0]) || !std::isfinite(nu[0]) || !std::isfinite(nd[0])) continue;
      const Eigen::Vector3d pl = backProject(c, u - step, v, depth_m.at<float>(v, u - step));
      const Eigen::Vector3d pr = backProject(c, u + step, v, depth_m.at<float>(v, u + step));
      const Eigen::Vector3d pu = backProject(c, u, v - step, depth_m.at<float>(v - step, u));
      const Eigen::Vector3d pd = backProject(c, u, v + step, depth_m.at<float>(v + step, u));
      // Normal change per unit arc along each image axis: 1 / R on a sphere of radius R.
      const double ku = cv::norm(nr - nl) / std::max(1e-9, (pr - pl).norm());
      const double kv = cv::norm(nd - nu) / std::max(1e-9, (pd - pu).norm());
      curvature.at<float>(v, u) = float(std::sqrt(0.5 * (ku * ku + kv * kv)));
    }
  return curvature;
}

}  // namespace

cv::Mat surfaceCurvature(const cv::Mat& depth_m, const PinholeCamera& c, int step) {
  if (depth_m.type() != CV_32FC1) throw std::invalid_argument("surfaceCurvature: needs CV_32FC1 depth (m)");
  step = std::max(1, step);
  return curvatureFromNormals(depth_m, surfaceNormals(depth_m, c, step), c, step);
}

cv::Mat occluderMask(const cv::Mat& reference_depth_m, const cv::Mat& live_depth, const OcclusionParams& p) {
  if (reference_depth_m.type() != CV_32FC1)
    throw std::invalid_argument("occluderMask: reference depth must be CV_32FC1");
  const cv::Mat live = toMetres(live_depth);
  if (live.size() != reference_depth_m.size()) throw std::invalid_argument("occluderMask: depth images of two sizes");
  cv::Mat mask(live.size(), CV_8UC1, cv::Scalar(0));
  bool any = false;
  for (int v = 0; v < live.rows; ++v) {
    const float* r = reference_depth_m.ptr<float>(v);
    const float* l = live.ptr<float>(v);
    uchar* m = mask.ptr<uchar>(v);
    for (int u = 0; u < live.cols; ++u)
      if (valid(r[u]) && valid(l[u]) && l[u] < r[u] - (p.margin_m + 3 * kinectSigma(l[u]))) m[u] = 255, any = true;
  }
  if (!any) return mask;
  if (p.open_px > 0) cv::morphologyEx(mask, mask, cv::MORPH_OPEN, ellipse(p.open_px));
  if (p.close_px > 0) cv::morphologyEx(mask, mask, cv::MORPH_CLOSE, ellipse(p.close_px));
  if (p.min_area_px > 1) {
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
    std::vector<uchar> keep(std::size_t(n), 0);
    for (int i = 1; i < n; ++i) keep[std::size_t(i)] = stats.at<int>(i, cv::CC_STAT_AREA) >= p.min_area_px;
    for (int v = 0; v < mask.rows; ++v) {
      const int* lab = labels.ptr<int>(v);
      uchar* m = mask.ptr<uchar>(v);
      for (int u = 0; u < mask.cols; ++u) m[u] = keep[std::size_t(lab[u])] ? m[u] : 0;
    }
  }
  if (p.grow_px > 0) cv::dilate(mask, mask, ellipse(p.grow_px));
  return mask;
}

cv::Mat interpolateMasks(const cv::Mat& before, const cv::Mat& after, double w, const cv::Mat& region) {
  if (before.type() != CV_8UC1 || after.type() != CV_8UC1 || before.size() != after.size())
    throw std::invalid_argument("interpolateMasks: two CV_8UC1 masks of one size");
  if (!region.empty() && (region.type() != CV_8UC1 || region.size() != before.size()))
    throw std::invalid_argument("interpolateMasks: the region must be CV_8UC1 of the masks' size");
  if (w <= 0) return before.clone();
  if (w >= 1) return after.clone();
  if (cv::countNonZero(before) == 0 || cv::countNonZero(after) == 0)
    return w < 0.5 ? before.clone() : after.clone();  // appearing or vanishing: the nearer one
  // The nearer mask moved by its share of the motion between the two: a hand moves rigidly
  // over 33 ms (blending the masks' distance fields instead widened fingers that move by more
  // than the gap between them).
  constexpr int kMaxShiftPx = 40;
  const cv::Rect roi = nonZeroBounds(before | after, kMaxShiftPx);
  const cv::Point2d motion = maskMotion(before, after, region, roi, kMaxShiftPx);
  const bool from_before = w < 0.5;
  const cv::Point2d shift = from_before ? motion * w : -motion * (1 - w);
  const cv::Mat translation = (cv::Mat_<double>(2, 3) << 1, 0, shift.x, 0, 1, shift.y);
  cv::Mat moved;
  cv::warpAffine(from_before ? before : after, moved, translation, before.size(), cv::INTER_NEAREST,
                 cv::BORDER_CONSTANT, 0);
  if (region.empty()) return moved;
  // A hand reaching past the region's edge covers the edge in both frames: there it stays
  // where both masks agree, instead of moving off the edge with the rest.
  const int reach = int(std::ceil(std::hypot(shift.x, shift.y))) + 1;
  cv::Mat inner, edge;
  cv::erode(region, inner, ellipse(reach));
  cv::bitwise_and(region, ~inner, edge);
  cv::Mat kept = before & after & edge;
  return (moved & region) | kept;
}

cv::Mat dilateOnContours(const cv::Mat& depth_m, int dilate_px) {
  if (depth_m.type() != CV_32FC1) throw std::invalid_argument("dilateOnContours: needs CV_32FC1 depth (m)");
  cv::Mat clean = depth_m.clone();
  cv::patchNaNs(clean, 0);  // NaN: no depth
  if (dilate_px <= 0) return clean;
  cv::Mat grown;
  cv::dilate(clean, grown, ellipse(dilate_px));
  grown.copyTo(clean, clean <= 0);
  return clean;
}

namespace {

// The part of the image compositing can change: the volume's footprint (and VB-MRI's mask),
// with a margin for the occlusion mask's morphology. Everything else is the camera image.
cv::Rect workRegion(const CompositingFrame& f, int margin) {
  int u0 = f.volume.cols, v0 = f.volume.rows, u1 = -1, v1 = -1;
  for (int v = 0; v < f.volume.rows; ++v) {
    const cv::Vec4b* row = f.volume.ptr<cv::Vec4b>(v);
    const uchar* sub = f.subtraction.empty() ? nullptr : f.subtraction.ptr<uchar>(v);
    for (int u = 0; u < f.volume.cols; ++u)
      if (row[u][3] || (sub && sub[u]))
        u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
  }
  if (u1 < 0) return cv::Rect();
  return cv::Rect(cv::Point(u0 - margin, v0 - margin), cv::Point(u1 + margin + 1, v1 + margin + 1)) &
         cv::Rect(0, 0, f.volume.cols, f.volume.rows);
}

CompositingFrame cropFrame(const CompositingFrame& f, const cv::Rect& r) {
  auto crop = [&](const cv::Mat& m) { return m.empty() ? cv::Mat() : m(r); };
  CompositingFrame c;
  c.colour = crop(f.colour), c.volume = crop(f.volume), c.volume_depth = crop(f.volume_depth);
  c.reference_depth = crop(f.reference_depth), c.live_depth = crop(f.live_depth);
  c.live_depth_after = crop(f.live_depth_after), c.reference_depth_after = crop(f.reference_depth_after);
  c.live_weight = f.live_weight;
  c.background = crop(f.background), c.subtraction = crop(f.subtraction);
  return c;
}

}  // namespace

void Compositor::compose(const CompositingFrame& f, const PinholeCamera& camera, const CompositingParams& p,
                         CompositingResult& out) {
  validate(f, p);
  out.focus.reset();
  out.occlusion = cv::Mat(f.colour.size(), CV_8UC1, cv::Scalar(0));
  out.beta = cv::Mat(f.colour.size(), CV_32FC1, cv::Scalar(1));
  f.colour.copyTo(out.image);
  if (f.volume.empty()) return;  // nothing rendered this frame: the camera image
  const cv::Rect roi = workRegion(f, 8 + p.occlusion.close_px + p.occlusion.grow_px);
  if (roi.empty()) return;
  PinholeCamera shifted = camera;
  shifted.cx -= roi.x, shifted.cy -= roi.y;
  composeRegion(cropFrame(f, roi), shifted, p, region_);
  region_.image.copyTo(out.image(roi));
  region_.occlusion.copyTo(out.occlusion(roi));
  region_.beta.copyTo(out.beta(roi));
  out.focus = region_.focus;
}

void Compositor::composeRegion(const CompositingFrame& f, const PinholeCamera& camera, const CompositingParams& p,
                               CompositingResult& out) {
  const cv::Size size = f.colour.size();
  out.focus.reset();
  out.occlusion = cv::Mat(size, CV_8UC1, cv::Scalar(0));
  out.beta = cv::Mat(size, CV_32FC1, cv::Scalar(1));
  f.colour.copyTo(out.image);  // compose() has checked that there is a volume image

  const cv::Mat skin = skinDepth(f.reference_depth, f.volume_depth);
  if (p.occlusion.enabled && !f.live_depth.empty() && !skin.empty()) {
    out.occlusion = occluderMask(skin, f.live_depth, p.occlusion);
    // Nothing in front in the nearer frame: nothing to place (interpolateMasks keeps the
    // nearer mask for an occluder appearing), so the other frame's mask is not needed.
    const bool nearer_is_before = f.live_weight < 0.5;
    if (!f.live_depth_after.empty() && f.live_weight > 0 &&
        (!nearer_is_before || cv::countNonZero(out.occlusion) > 0)) {
      const cv::Mat skin_after =
          f.reference_depth_after.empty() ? skin : skinDepth(f.reference_depth_after, f.volume_depth);
      out.occlusion = interpolateMasks(out.occlusion, occluderMask(skin_after, f.live_depth_after, p.occlusion),
                                       std::min(1.0, f.live_weight), skin > 0);
    }
  }
  volumeGrey(f.volume, grey_);
  const bool vb = p.technique == Technique::VisibleBackgroundCt || p.technique == Technique::VisibleBackgroundMri;

  if (vb) {
    // Algorithm 3: the real image outside the (dilated) model and where something is in front
    // of it; inside the subtraction mask the volume over the background.
    const cv::Mat ref = f.reference_depth.empty() ? cv::Mat(size, CV_32FC1, cv::Scalar(0))
                                                  : dilateOnContours(f.reference_depth, p.background.dilate_px);
    cv::Mat subtraction;
    if (p.technique == Technique::VisibleBackgroundCt) {
      cv::compare(grey_, p.contours.threshold, subtraction, cv::CMP_GT);  // the clipped volume, binarized
    } else {
      subtraction = f.subtraction != 0;
      if (p.background.dilate_px > 0) cv::dilate(subtraction, subtraction, ellipse(p.background.dilate_px));
    }
    const bool ct = p.technique == Technique::VisibleBackgroundCt;
    const float w_gray = float(p.background.w_gray_level);
    for (int v = 0; v < size.height; ++v) {
      const float* r = ref.ptr<float>(v);
      const uchar* occ = out.occlusion.ptr<uchar>(v);
      const uchar* sub = subtraction.ptr<uchar>(v);
      const float* g = grey_.ptr<float>(v);
      const cv::Vec4b* vol = f.volume.ptr<cv::Vec4b>(v);
      const cv::Vec3b* bg = f.background.ptr<cv::Vec3b>(v);
      cv::Vec3b* o = out.image.ptr<cv::Vec3b>(v);
      for (int u = 0; u < size.width; ++u) {
        if (!(r[u] > 0) || occ[u] || !sub[u]) continue;  // I_real
        const float a = vol[u][3] / 255.0f;
        cv::Vec3f medical;  // the volume over the background
        for (int c = 0; c < 3; ++c) medical[c] = a * vol[u][c] + (1 - a) * bg[u][c];
        float beta = 0;
        if (ct)
          beta = g[u] < w_gray ? g[u] : 0.0f;  // soft tissue blended with the background
        else if (vol[u][3] == 0)
          beta = 1;  // MRI: no data, the background
        for (int c = 0; c < 3; ++c) o[u][c] = cv::saturate_cast<uchar>(beta * bg[u][c] + (1 - beta) * medical[c]);
      }
    }
    return;
  }

  // Eq. 4.8-4.9: I_final = beta I_real + (1 - beta) I_medical, I_medical the volume over I_real.
  cv::Mat beta(size, CV_32FC1, cv::Scalar(0));
  const bool cam = p.technique == Technique::Cam;
  const bool contours = p.technique == Technique::SmoothContours;
  if (contours) {
    beta = smoothContourAlphaOfGrey(grey_, p.contours) * p.contours.w_c;
  }
  if (cam || (contours && p.contours.with_falloff)) {
    const cv::Mat surface = skin.empty() ? cv::Mat(size, CV_32FC1, cv::Scalar(0)) : skin;
    out.focus = p.cam.focus ? p.cam.focus : lineOfSightFocus(surface, camera);
    const int step = std::max(1, p.cam.normal_step_px);
    const cv::Mat normals = cam ? surfaceNormals(surface, camera, step) : cv::Mat();
    const cv::Mat curvature = cam ? curvatureFromNormals(surface, normals, camera, step) : cv::Mat();
    // Per pixel in float, the falloff from the squared distance: (d / r)^e = (d^2 / r^2)^(e / 2),
    // without a pow for the default e = 2.
    const float inv_r2 = float(1.0 / std::max(1e-12, p.cam.radius_m * p.cam.radius_m));
    const float half_exponent = float(0.5 * p.cam.falloff_exponent);
    const bool squared = half_exponent == 1.f;
    const float curvature_scale = float(p.cam.curvature_scale_m), incidence_weight = float(p.cam.incidence_weight);
    const Eigen::Vector3f focus =
        out.focus ? Eigen::Vector3f(out.focus->cast<float>()) : Eigen::Vector3f(Eigen::Vector3f::Zero());
    const float fx = float(camera.fx), fy = float(camera.fy), cx = float(camera.cx), cy = float(camera.cy);
    for (int v = 0; v < size.height; ++v) {
      const cv::Vec4b* vol = f.volume.ptr<cv::Vec4b>(v);
      const float* s = surface.ptr<float>(v);
      const cv::Vec3f* nrow = cam ? normals.ptr<cv::Vec3f>(v) : nullptr;
      const float* krow = cam ? curvature.ptr<float>(v) : nullptr;
      float* b = beta.ptr<float>(v);
      for (int u = 0; u < size.width; ++u) {
        if (vol[u][3] == 0) continue;
        if (!valid(s[u]) || !out.focus) {
          b[u] = 1;  // no skin to place the volume on: the real image
          continue;
        }
        const Eigen::Vector3f point((u - cx) / fx * s[u], (v - cy) / fy * s[u], s[u]);
        const float d2 = (point - focus).squaredNorm() * inv_r2;
        float alpha = squared ? d2 : std::pow(d2, half_exponent);
        if (cam) {
          const cv::Vec3f& n = nrow[u];
          const float cos_incidence =
              std::isfinite(n[0]) ? std::abs(n[0] * point.x() + n[1] * point.y() + n[2] * point.z()) / point.norm()
                                  : 1.f;
          alpha = std::max(alpha, krow[u] * curvature_scale + incidence_weight * (1 - cos_incidence));
        }
        b[u] = std::max(b[u], alpha);
      }
    }
  }
  cv::min(beta, 1.0, beta);
  cv::max(beta, 0.0, beta);
  for (int v = 0; v < size.height; ++v) {
    const cv::Vec4b* vol = f.volume.ptr<cv::Vec4b>(v);
    const uchar* occ = out.occlusion.ptr<uchar>(v);
    const float* b = beta.ptr<float>(v);
    const cv::Vec3b* real = f.colour.ptr<cv::Vec3b>(v);
    cv::Vec3b* o = out.image.ptr<cv::Vec3b>(v);
    for (int u = 0; u < size.width; ++u) {
      if (vol[u][3] == 0 || occ[u]) continue;
      const float w = (1 - b[u]) * (vol[u][3] / 255.0f);  // the volume's share of the pixel
      for (int c = 0; c < 3; ++c) o[u][c] = cv::saturate_cast<uchar>(real[u][c] + w * (float(vol[u][c]) - real[u][c]));
    }
  }
  beta.copyTo(out.beta);
  out.beta.setTo(1, out.occlusion);
}

void BackgroundAverager::add(const cv::Mat& rgb8) {
  if (rgb8.type() != CV_8UC3) throw std::invalid_argument("background: the colour image must be CV_8UC3");
  if (!sum_.empty() && rgb8.size() != sum_.size())
    throw std::invalid_argument("background: the colour image changed size during the capture");
  if (sum_.empty()) sum_ = cv::Mat(rgb8.size(), CV_32FC3, cv::Scalar::all(0));
  cv::accumulate(rgb8, sum_);
  ++count_;
}

cv::Mat BackgroundAverager::mean() const {
  cv::Mat out;
  if (count_ > 0) sum_.convertTo(out, CV_8UC3, 1.0 / count_);
  return out;
}

}  // namespace marvis_render
