#include "marvis_render/registration.hpp"

#include <nanoflann.hpp>
#include <omp.h>

#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>

namespace marvis_render {
namespace {

constexpr double kDeg = M_PI / 180.0;

template <class Vec>
bool allFinite(const std::vector<Vec>& v) {
  return std::all_of(v.begin(), v.end(), [](const Vec& x) { return x.allFinite(); });
}

// The q-quantile of the values (0 <= q <= 1).
float quantile(std::vector<float> v, float q) {
  if (v.empty()) return 0;
  const std::size_t k = std::min(v.size() - 1, std::size_t(q * float(v.size() - 1) + 0.5f));
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(k), v.end());
  return v[k];
}

// The face's profile, points already in head axes (x anterior, z superior): per height bin
// the most anterior point of the surface within `half_width` of its middle (left to right).
struct Profile {
  float y_mid = 0, z0 = 0, bin = 0.002f;
  std::vector<float> front;  // NaN where the surface has no point
};

Profile profileOf(const std::vector<Eigen::Vector3d>& p, float half_width, float bin) {
  Profile out;
  out.bin = bin;
  std::vector<float> ys, zs;
  for (const auto& x : p) ys.push_back(float(x.y())), zs.push_back(float(x.z()));
  out.z0 = quantile(zs, 0.0f);
  const int bins = std::max(1, int((quantile(zs, 1.0f) - out.z0) / bin) + 1);
  auto binOf = [&](const Eigen::Vector3d& x) { return std::clamp(int((float(x.z()) - out.z0) / bin), 0, bins - 1); };
  // The middle: where the ridge of the face (nose, lips, chin: the most anterior point of each
  // height near the middle) lies left to right.
  const float guess = quantile(ys, 0.5f);
  std::vector<float> ridge_x(std::size_t(bins), -1e9f), ridge_y(std::size_t(bins), NAN);
  for (const auto& x : p)
    if (std::abs(float(x.y()) - guess) < 0.03f && float(x.x()) > ridge_x[std::size_t(binOf(x))]) {
      ridge_x[std::size_t(binOf(x))] = float(x.x());
      ridge_y[std::size_t(binOf(x))] = float(x.y());
    }
  std::vector<float> ridge;
  for (float y : ridge_y)
    if (std::isfinite(y)) ridge.push_back(y);
  out.y_mid = ridge.empty() ? guess : quantile(ridge, 0.5f);
  out.front.assign(std::size_t(bins), NAN);
  for (const auto& x : p) {
    if (std::abs(float(x.y()) - out.y_mid) > half_width) continue;
    float& f = out.front[std::size_t(binOf(x))];
    if (!(f >= float(x.x()))) f = float(x.x());
  }
  return out;
}

// The shift (dx, dz) that lays the skin's profile onto the model's: every height offset is
// tried; the anterior offset is the median difference where both have a profile, and the
// offset whose differences deviate least from it wins (at least `min_overlap` of height).
// False when no offset overlaps enough.
bool matchProfiles(const Profile& model, const Profile& skin, float max_shift, float min_overlap,
                   Eigen::Vector2d& shift) {
  const float bin = model.bin;
  const int need = int(min_overlap / bin);
  // Skin bin k lies on model bin k + o when the skin moves up by dz = model.z0 - skin.z0 + o bin.
  const float origin = model.z0 - skin.z0;
  const int o_lo = int(std::floor((-max_shift - origin) / bin)), o_hi = int(std::ceil((max_shift - origin) / bin));
  double best = 1e9;
  std::vector<float> diff;
  for (int o = o_lo; o <= o_hi; ++o) {
    diff.clear();
    for (int k = 0; k < int(skin.front.size()); ++k) {
      const int m = k + o;
      if (m < 0 || m >= int(model.front.size())) continue;
      if (std::isfinite(skin.front[std::size_t(k)]) && std::isfinite(model.front[std::size_t(m)]))
        diff.push_back(model.front[std::size_t(m)] - skin.front[std::size_t(k)]);
    }
    if (int(diff.size()) < need) continue;
    const float dx = quantile(diff, 0.5f);
    double cost = 0;
    for (float v : diff) cost += std::abs(v - dx);
    cost /= double(diff.size());
    if (cost < best) {
      best = cost;
      shift = Eigen::Vector2d(dx, origin + o * bin);
    }
  }
  return best < 1e9;
}

// Robust extent (5 % to 95 %) along one axis.
float extent(const std::vector<Eigen::Vector3d>& p, int axis) {
  std::vector<float> v;
  v.reserve(p.size());
  for (const auto& x : p) v.push_back(float(x[axis]));
  return quantile(v, 0.95f) - quantile(v, 0.05f);
}

Eigen::Matrix3d expRotation(const Eigen::Vector3d& w) {
  const double a = w.norm();
  return a < 1e-12 ? Eigen::Matrix3d::Identity() : Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

// The model's mapping into the volume frame being estimated, volume_from_head:
// p = diag(s) R (x - c) + b, c the model's centre.
struct Mapping {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d s = Eigen::Vector3d::Ones(), b = Eigen::Vector3d::Zero();
};

Mapping mappingFrom(const Placement& h, const Eigen::Vector3d& c) {
  Mapping m;
  m.R = h.rotation.transpose();
  m.s = h.scale.cwiseInverse();
  m.b = m.s.asDiagonal() * (m.R * (c - h.translation));
  return m;
}

Placement placementFrom(const Mapping& m, const Eigen::Vector3d& c) {
  Placement h;
  h.rotation = m.R.transpose();
  h.scale = m.s.cwiseInverse();
  h.translation = c - h.rotation * (h.scale.asDiagonal() * m.b);
  return h;
}

struct Score {
  bool ok = false;
  double inlier_ratio = 0, rms = 0;
  bool betterThan(const Score& o) const {
    if (ok != o.ok) return ok;
    if (std::abs(inlier_ratio - o.inlier_ratio) > 1e-3) return inlier_ratio > o.inlier_ratio;
    return rms < o.rms;
  }
};

// Model points relative to its centre, with normals.
struct Source {
  std::vector<Eigen::Vector3d> x, m;
};

}  // namespace

// --- anatomy and placements ---------------------------------------------------------------

Eigen::Matrix3d nearestRotation(const Eigen::Matrix3d& m) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

Eigen::Matrix3d presetRotation(const VolumeAnatomy& anatomy) {
  const Eigen::Vector3d a = anatomy.anterior, s = anatomy.superior;
  if (!(a.norm() > 0) || !(s.norm() > 0) || !a.allFinite() || !s.allFinite())
    throw std::invalid_argument("volume anatomy: anterior and superior must be non-zero directions");
  const Eigen::Vector3d an = a.normalized(), sn = s.normalized();
  if (std::abs(an.dot(sn)) > 1e-6)
    throw std::invalid_argument("volume anatomy: anterior and superior are not orthogonal");
  Eigen::Matrix3d R;
  R.row(0) = an.transpose();
  R.row(1) = sn.cross(an).transpose();  // the patient's left
  R.row(2) = sn.transpose();
  return R;
}

Eigen::Affine3d Placement::matrix() const {
  Eigen::Affine3d m = Eigen::Affine3d::Identity();
  m.linear() = rotation * scale.asDiagonal();
  m.translation() = translation;
  return m;
}

Placement Placement::fromMatrix(const Eigen::Matrix4d& m, double tolerance) {
  if (!m.allFinite()) throw std::invalid_argument("the transform has non-finite entries");
  if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9)
    throw std::invalid_argument("the transform's last row is not 0 0 0 1");
  const Eigen::Matrix3d A = m.topLeftCorner<3, 3>();
  Placement p;
  for (int a = 0; a < 3; ++a) {
    p.scale[a] = A.col(a).norm();
    if (!(p.scale[a] > 1e-9)) throw std::invalid_argument("the transform collapses an axis (zero scale)");
  }
  const Eigen::Matrix3d R = A * p.scale.cwiseInverse().asDiagonal();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > tolerance)
    throw std::invalid_argument("the transform is not a rotation times a scale per volume axis (it shears)");
  if (R.determinant() < 0) throw std::invalid_argument("the transform mirrors (negative determinant)");
  p.rotation = nearestRotation(R);
  p.translation = m.topRightCorner<3, 1>();
  return p;
}

// --- coarse: Algorithm 2 ------------------------------------------------------------------

Placement coarseRegistration(const OrientedPoints& model, const OrientedPoints& skin, const CoarseParams& params) {
  if (model.empty() || skin.empty()) throw std::invalid_argument("coarse registration: the model or the skin is empty");
  const Eigen::Matrix3d R0 = presetRotation(params.anatomy);
  // The skin's part that faces forward as far as the model's own surface does (the camera saw
  // the front and the sides), in head axes.
  std::vector<float> facing;
  for (const auto& n : model.normals) facing.push_back(n.x());
  const float front_cos =
      params.front_min_cos > -1.f ? std::clamp(quantile(facing, 0.05f), -0.5f, 0.8f) : params.front_min_cos;
  std::vector<Eigen::Vector3d> front, head;
  for (std::size_t i = 0; i < skin.size(); ++i)
    if ((R0 * skin.normals[i].cast<double>()).x() > front_cos) front.push_back(R0 * skin.points[i].cast<double>());
  if (front.empty())
    throw std::invalid_argument("coarse registration: no skin faces forward (check the volume's anatomy axes)");
  for (const auto& x : model.points) head.push_back(x.cast<double>());
  Placement p;
  p.rotation = R0;
  if (params.estimate_scale) {
    // Left-right and top-bottom extents; front-back as their mean (the model sees only the front).
    const double sy = extent(head, 1) / std::max(1e-6f, extent(front, 1));
    const double sz = extent(head, 2) / std::max(1e-6f, extent(front, 2));
    const Eigen::Vector3d head_scale(0.5 * (sy + sz), sy, sz);
    p.scale = (R0.transpose().cwiseAbs() * head_scale);  // into the volume's axes (R0 permutes them)
    for (auto& x : front) x = R0 * p.scale.asDiagonal() * R0.transpose() * x;
  }
  // The translation from the faces' profiles: left-right their middles, front-back and up-down
  // the offset at which the skin's profile (forehead, nose, lips, chin) lies on the model's.
  const Profile model_profile = profileOf(head, params.profile_half_width, params.profile_bin);
  const Profile skin_profile = profileOf(front, params.profile_half_width, params.profile_bin);
  Eigen::Vector2d shift;
  if (!matchProfiles(model_profile, skin_profile, params.profile_max_shift, params.profile_min_overlap, shift))
    throw std::invalid_argument("coarse registration: the model's and the skin's face profiles do not overlap");
  p.translation = Eigen::Vector3d(shift.x(), model_profile.y_mid - skin_profile.y_mid, shift.y());
  return p;
}

// --- fine: trimmed point-to-plane ICP from several starts -----------------------------------

struct SkinRegistration::Index {
  OrientedPoints skin;
  struct Adaptor {
    const std::vector<Eigen::Vector3f>* p;
    std::size_t kdtree_get_point_count() const { return p->size(); }
    float kdtree_get_pt(std::size_t i, std::size_t d) const { return (*p)[i][int(d)]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
      return false;
    }
  } adaptor;
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor>, Adaptor, 3>;
  std::unique_ptr<Tree> tree;

  explicit Index(OrientedPoints s) : skin(std::move(s)) {
    adaptor.p = &skin.points;
    tree = std::make_unique<Tree>(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  }
  // Nearest skin point: index and squared distance.
  std::pair<std::uint32_t, float> nearest(const Eigen::Vector3f& q) const {
    std::uint32_t id = 0;
    float d2 = 0;
    nanoflann::KNNResultSet<float, std::uint32_t> result(1);
    result.init(&id, &d2);
    tree->findNeighbors(result, q.data(), nanoflann::SearchParams());
    return {id, d2};
  }
};

namespace {

struct Match {
  std::uint32_t source, skin;
  float d2;
  double r;
};

// ICP iterations on one start; the score with the final mapping.
Score runIcp(const SkinRegistration::Index& index, const Source& src, Mapping& m, int iterations, float gate0,
             float gate1, const FineParams& fp, const Eigen::Vector3d& s0) {
  const double cos_max = std::cos(fp.max_normal_angle_deg * kDeg);
  const int dof = fp.estimate_scale ? 9 : 6;
  std::vector<Match> matches;
  matches.reserve(src.x.size());
  auto match = [&](float gate) {
    matches.clear();
    for (std::uint32_t i = 0; i < src.x.size(); ++i) {
      const Eigen::Vector3d y = m.R * src.x[i];
      const Eigen::Vector3d p = m.s.cwiseProduct(y) + m.b;
      const auto [j, d2] = index.nearest(p.cast<float>());
      if (d2 > gate * gate) continue;
      const Eigen::Vector3d n = index.skin.normals[j].cast<double>();
      if ((m.R * src.m[i]).dot(n) < cos_max) continue;
      matches.push_back({i, j, d2, n.dot(p - index.skin.points[j].cast<double>())});
    }
  };
  Score score;
  double rms = 0;
  for (int it = 0; it < iterations; ++it) {
    const float gate = iterations > 1 ? gate0 * std::pow(gate1 / gate0, float(it) / float(iterations - 1)) : gate1;
    match(gate);
    if (matches.size() < 30) return score;  // lost: not ok
    const std::size_t keep = std::max<std::size_t>(30, std::size_t(fp.trim * float(matches.size())));
    if (keep < matches.size()) {
      std::nth_element(matches.begin(), matches.begin() + std::ptrdiff_t(keep), matches.end(),
                       [](const Match& a, const Match& b) { return a.d2 < b.d2; });
      matches.resize(keep);
    }
    Eigen::Matrix<double, 9, 9> H = Eigen::Matrix<double, 9, 9>::Zero();
    Eigen::Matrix<double, 9, 1> g = Eigen::Matrix<double, 9, 1>::Zero();
    double sum_r2 = 0;
    for (const Match& c : matches) {
      const Eigen::Vector3d y = m.R * src.x[c.source];
      const Eigen::Vector3d n = index.skin.normals[c.skin].cast<double>();
      Eigen::Matrix<double, 9, 1> J;
      J << y.cross(m.s.cwiseProduct(n)), n.cwiseProduct(y), n;
      H.selfadjointView<Eigen::Upper>().rankUpdate(J);
      g += J * c.r;
      sum_r2 += c.r * c.r;
    }
    rms = std::sqrt(sum_r2 / double(matches.size()));
    Eigen::Matrix<double, 9, 9> Hf = H.selfadjointView<Eigen::Upper>();
    if (dof == 6) {  // no scale: drop its block
      Hf.block<3, 9>(3, 0).setZero();
      Hf.block<9, 3>(0, 3).setZero();
      Hf.block<3, 3>(3, 3).setIdentity();
      g.segment<3>(3).setZero();
    } else {  // a weak pull towards the start's scale keeps a flat face from stretching freely
      const double mu = 1e-4 * double(matches.size());
      Hf.block<3, 3>(3, 3) += mu * Eigen::Matrix3d::Identity();
      g.segment<3>(3) += mu * (m.s - s0);
    }
    Hf.diagonal().array() += 1e-9;
    const Eigen::Matrix<double, 9, 1> d = -Hf.ldlt().solve(g);
    if (!d.allFinite()) return score;
    m.R = nearestRotation(expRotation(d.head<3>()) * m.R);
    if (dof == 9)
      for (int a = 0; a < 3; ++a)
        m.s[a] = std::clamp(m.s[a] + d[3 + a], s0[a] * (1 - fp.max_scale_change), s0[a] * (1 + fp.max_scale_change));
    m.b += d.tail<3>();
    if (d.head<3>().norm() < 1e-6 && d.tail<3>().norm() < 1e-7 && it >= 3 && gate <= gate1 * 1.01f) break;
  }
  match(fp.inlier_distance);
  score.ok = true;
  score.inlier_ratio = double(matches.size()) / double(src.x.size());
  score.rms = rms;
  return score;
}

Source sourceFrom(const OrientedPoints& model, float step, int max_points, const Eigen::Vector3d& c) {
  OrientedPoints sub = voxelSubsample(model, step);
  Source s;
  const std::size_t stride =
      std::max<std::size_t>(1, (sub.size() + std::size_t(max_points) - 1) / std::size_t(max_points));
  for (std::size_t i = 0; i < sub.size(); i += stride) {
    s.x.push_back(sub.points[i].cast<double>() - c);
    s.m.push_back(sub.normals[i].cast<double>().normalized());
  }
  return s;
}

}  // namespace

SkinRegistration::SkinRegistration(OrientedPoints skin) {
  if (skin.size() < 100 || skin.normals.size() != skin.points.size())
    throw std::invalid_argument("skin registration: the volume's skin has " + std::to_string(skin.size()) +
                                " points (at least 100 needed: is the iso-value right?)");
  index_ = std::make_unique<Index>(std::move(skin));
}
SkinRegistration::~SkinRegistration() = default;
SkinRegistration::SkinRegistration(SkinRegistration&&) noexcept = default;
SkinRegistration& SkinRegistration::operator=(SkinRegistration&&) noexcept = default;
const OrientedPoints& SkinRegistration::skin() const { return index_->skin; }

RegistrationResult SkinRegistration::refine(const OrientedPoints& model, const Placement& initial,
                                            const FineParams& fp) const {
  const auto t0 = std::chrono::steady_clock::now();
  if (model.size() < 100 || model.normals.size() != model.points.size())
    throw std::invalid_argument("registration: the reference model has " + std::to_string(model.size()) +
                                " points (at least 100 with normals needed)");
  if (!allFinite(model.points) || !allFinite(model.normals))
    throw std::invalid_argument("registration: the reference model has non-finite points or normals");
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& x : model.points) c += x.cast<double>();
  c /= double(model.size());
  const Source coarse_src = sourceFrom(model, fp.sample_step, fp.max_start_points, c);
  const Source fine_src = sourceFrom(model, fp.refine_step, fp.max_refine_points, c);
  const Mapping start = mappingFrom(initial, c);

  struct Trial {
    Mapping m;
    Score score;
  };
  std::vector<Eigen::Matrix3d> turns;
  for (float yaw : fp.start_yaw_deg)
    for (float pitch : fp.start_pitch_deg)
      for (float roll : fp.start_roll_deg)
        turns.push_back((Eigen::AngleAxisd(yaw * kDeg, Eigen::Vector3d::UnitZ()) *
                         Eigen::AngleAxisd(pitch * kDeg, Eigen::Vector3d::UnitY()) *
                         Eigen::AngleAxisd(roll * kDeg, Eigen::Vector3d::UnitX()))
                            .toRotationMatrix());
  if (turns.empty()) turns.push_back(Eigen::Matrix3d::Identity());
  std::vector<Trial> trials(turns.size());
  const int threads = fp.threads > 0 ? fp.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int k = 0; k < int(turns.size()); ++k) {
    Trial& t = trials[std::size_t(k)];
    t.m = start;
    t.m.R = start.R * turns[std::size_t(k)];  // the model turned about its centre
    t.score = runIcp(*index_, coarse_src, t.m, fp.start_iterations, fp.start_gate, fp.final_gate, fp, start.s);
  }
  std::vector<int> order(trials.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return trials[a].score.betterThan(trials[b].score); });
  const int refined = std::min<int>(std::max(1, fp.refined_starts), int(order.size()));
  std::vector<Trial> finals(static_cast<std::size_t>(refined) + 0);
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int k = 0; k < refined; ++k) {
    finals[std::size_t(k)].m = trials[std::size_t(order[std::size_t(k)])].m;
    finals[std::size_t(k)].score = runIcp(*index_, fine_src, finals[std::size_t(k)].m, fp.refine_iterations,
                                          2 * fp.final_gate, fp.final_gate, fp, start.s);
  }
  int best = 0;
  for (int k = 1; k < refined; ++k)
    if (finals[std::size_t(k)].score.betterThan(finals[std::size_t(best)].score)) best = k;

  RegistrationResult r;
  const Trial& w = finals[std::size_t(best)];
  r.placement = placementFrom(w.m, c);
  r.start = order[std::size_t(best)];
  r.starts = int(turns.size());
  r.rms_mm = w.score.rms * 1e3;
  r.inlier_ratio = w.score.inlier_ratio;
  r.converged = w.score.ok && w.score.inlier_ratio >= fp.min_inlier_ratio && w.score.rms <= fp.max_rms;
  r.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  char text[256];
  std::snprintf(text, sizeof text,
                "%s: %.0f %% of the model within %.1f mm of the skin, residual %.2f mm RMS (start %d of %d, %.0f ms)",
                r.converged ? "converged" : "did not converge", 100 * r.inlier_ratio, fp.inlier_distance * 1e3,
                r.rms_mm, r.start + 1, r.starts, r.ms);
  r.message = text;
  return r;
}

}  // namespace marvis_render
