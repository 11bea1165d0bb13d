// Known answers for the ray caster: analytic spheres and fields, the pre-integration integral,
// filters, clipping, lighting, and options that must not change the picture.
#include "marvis_render/ray_caster.hpp"
#include "marvis_render/render_setup.hpp"
#include "marvis_render/sh_light.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

using namespace marvis_render;

namespace {

// A cube of n^3 voxels, 1 mm apart, index = physical mm (identity placement).
Volume field(int n, const std::function<float(double, double, double)>& f, double spacing = 1.0) {
  Volume v;
  v.size = Eigen::Vector3i(n, n, n);
  v.spacing = Eigen::Vector3d::Constant(spacing);
  v.data.resize(v.voxelCount());
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) v.at(i, j, k) = f(i * spacing, j * spacing, k * spacing);
  return v;
}

constexpr int kN = 64;
const Eigen::Vector3d kCentre(31.5, 31.5, 31.5);  // mm
constexpr double kRadius = 20;                    // mm

// Signed distance to the sphere, positive inside: its 0-level is the sphere.
Volume sphere() {
  return field(
      kN, [](double x, double y, double z) { return float(kRadius - (Eigen::Vector3d(x, y, z) - kCentre).norm()); });
}

// Opacity `a` per mm inside (value >= 0), white.
TransferFunction insideOpaque(float a) {
  return parseTransferFunction("point -100 1 1 1 0\npoint -0.001 1 1 1 0\npoint 0 1 1 1 " + std::to_string(a) +
                               "\npoint 100 1 1 1 " + std::to_string(a) + "\n");
}

// The camera 200 mm in front of the sphere's centre on -z (volume z = camera z).
PinholeCamera smallCamera() {
  PinholeCamera c;
  c.width = 80;
  c.height = 60;
  c.fx = c.fy = 300;
  c.cx = 39.5;
  c.cy = 29.5;
  return c;
}
Eigen::Isometry3d poseInFront() {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = -kCentre * 1e-3 + Eigen::Vector3d(0, 0, 0.2);  // metres
  return t;
}

Eigen::Vector3d pixelRay(const PinholeCamera& c, int u, int v) {
  return Eigen::Vector3d((u - c.cx) / c.fx, (v - c.cy) / c.fy, 1).normalized();
}

// Entry and exit distances (mm) of a camera ray through the sphere at 200 mm on the axis.
bool sphereChord(const Eigen::Vector3d& dir, double& t_in, double& t_out) {
  const Eigen::Vector3d c(0, 0, 200);
  const double b = dir.dot(c), disc = b * b - (c.squaredNorm() - kRadius * kRadius);
  if (disc <= 0) return false;
  t_in = b - std::sqrt(disc);
  t_out = b + std::sqrt(disc);
  return true;
}

RenderResult renderWith(RayCaster& rc, RenderOptions o, const PinholeCamera& cam = smallCamera()) {
  RenderResult r;
  rc.render(cam, poseInFront(), o, r);
  return r;
}

double maxAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  double m;
  cv::minMaxLoc(d.reshape(1), nullptr, &m);
  return m;
}

}  // namespace

TEST(RayCaster, DvrOfAHomogeneousSphereIsOneMinusExpOfTheChord) {
  RayCaster rc(sphere());
  const float a = 0.02f;
  rc.setTransferFunction(insideOpaque(a));
  RenderOptions o;
  o.step_mm = 0.1;
  const PinholeCamera cam = smallCamera();
  const RenderResult r = renderWith(rc, o);
  const double k = -std::log(1.0 - a);
  int checked = 0;
  for (int v = 0; v < cam.height; v += 3)
    for (int u = 0; u < cam.width; u += 3) {
      double t_in, t_out;
      const float alpha = r.rgba.at<cv::Vec4f>(v, u)[3];
      if (!sphereChord(pixelRay(cam, u, v), t_in, t_out)) {
        EXPECT_EQ(alpha, 0.0f) << u << "," << v;
        continue;
      }
      const double chord = t_out - t_in;
      if (chord < 6) continue;  // grazing rays: the trilinear distance field is not the sphere there
      EXPECT_NEAR(alpha, 1 - std::exp(-k * chord), 0.004) << u << "," << v << " chord " << chord;
      EXPECT_NEAR(r.rgba.at<cv::Vec4f>(v, u)[0], alpha, 1e-5);  // white, associated colour
      ++checked;
    }
  EXPECT_GT(checked, 50);
}

TEST(RayCaster, SpeedOptionsAndThreadsDoNotChangeTheImage) {
  RayCaster rc(sphere());
  rc.setTransferFunction(insideOpaque(0.3f));
  RenderOptions base;
  base.empty_space_skipping = false;
  base.early_termination = false;
  base.threads = 1;
  base.step_mm = 0.5;
  const RenderResult ref = renderWith(rc, base);
  RenderOptions ess = base;
  ess.empty_space_skipping = true;
  ess.threads = 3;
  EXPECT_EQ(maxAbsDiff(renderWith(rc, ess).rgba, ref.rgba), 0.0);
  RenderOptions ert = ess;
  ert.early_termination = true;
  EXPECT_LT(maxAbsDiff(renderWith(rc, ert).rgba, ref.rgba), 0.011);  // stops at 0.99
  RenderOptions adaptive = ert;
  adaptive.adaptive = true;
  EXPECT_LT(maxAbsDiff(renderWith(rc, adaptive).rgba, ref.rgba), 0.011);
  adaptive.empty_space_skipping = false;  // where the longer steps apply
  EXPECT_LT(maxAbsDiff(renderWith(rc, adaptive).rgba, ref.rgba), 0.011);
  // Jitter moves the samples but not the expected opacity.
  RenderOptions jitter = base;
  jitter.jitter = true;
  jitter.jitter_seed = 5;
  const RenderResult j = renderWith(rc, jitter);
  EXPECT_GT(maxAbsDiff(j.rgba, ref.rgba), 0.0);
  EXPECT_NEAR(cv::mean(j.rgba)[3], cv::mean(ref.rgba)[3], 2e-3);
}

TEST(RayCaster, MipFindsTheKnownMaximumAtItsDepth) {
  const Eigen::Vector3d peak(30, 34, 25);
  RayCaster rc(field(kN, [&](double x, double y, double z) {
    return float(100 * std::exp(-(Eigen::Vector3d(x, y, z) - peak).squaredNorm() / 50.0));
  }));
  rc.setTransferFunction(parseTransferFunction("point 0 0 0 0 1\npoint 100 1 1 1 1\n"));  // grey = value / 100
  RenderOptions o;
  o.mode = RenderMode::Mip;
  o.step_mm = 0.05;
  PinholeCamera cam = smallCamera();
  // The pixel that sees the peak.
  const Eigen::Vector3d p = peak - kCentre + Eigen::Vector3d(0, 0, 200);
  cam.cx = 39.5 - (cam.fx * p.x() / p.z() - std::round(cam.fx * p.x() / p.z()));
  const int u = int(std::lround(cam.fx * p.x() / p.z() + cam.cx)),
            v = int(std::lround(cam.fy * p.y() / p.z() + cam.cy));
  const RenderResult r = renderWith(rc, o, cam);
  const cv::Vec4f c = r.rgba.at<cv::Vec4f>(v, u);
  const Eigen::Vector3d ray = pixelRay(cam, u, v);
  const double closest = (p - ray * ray.dot(p)).squaredNorm();  // the ray passes this close to the peak
  EXPECT_NEAR(c[0], std::exp(-closest / 50.0), 0.012);          // trilinear error at the peak: h^2 f'' / 8
  EXPECT_NEAR(r.depth.at<float>(v, u), p.z() * 1e-3, 0.2e-3);
  double max_grey;
  cv::minMaxLoc(r.rgba.reshape(1, cam.height * cam.width).col(0), nullptr, &max_grey);
  EXPECT_NEAR(c[0], max_grey, 1e-6);  // no other pixel sees more
}

TEST(RayCaster, IsoSurfaceDepthOfAnAnalyticSphere) {
  RayCaster rc(sphere());
  rc.setTransferFunction(insideOpaque(1));
  for (bool tricubic : {false, true}) {
    RenderOptions o;
    o.mode = RenderMode::IsoSurface;
    o.iso_value = 0;
    o.step_mm = 0.7;
    o.tricubic = tricubic;
    const PinholeCamera cam = smallCamera();
    const RenderResult r = renderWith(rc, o);
    int hits = 0;
    for (int v = 0; v < cam.height; ++v)
      for (int u = 0; u < cam.width; ++u) {
        double t_in, t_out;
        const Eigen::Vector3d ray = pixelRay(cam, u, v);
        if (!sphereChord(ray, t_in, t_out) || t_out - t_in < 12) continue;  // away from grazing incidence
        ++hits;
        // The sampled distance field is the sphere to within its curvature error; the B-spline
        // smooths it (shifting the level by about -Laplacian/6 = 1/(3 r)).
        EXPECT_NEAR(r.depth.at<float>(v, u), t_in * ray.z() * 1e-3, tricubic ? 0.1e-3 : 0.05e-3)
            << u << "," << v << " tricubic " << tricubic;
        EXPECT_EQ(r.rgba.at<cv::Vec4f>(v, u)[3], 1.0f);
      }
    EXPECT_GT(hits, 300);
  }
}

TEST(RayCaster, IsoSurfaceIsBlinnPhongShadedByTheLight) {
  RayCaster rc(sphere());
  rc.setTransferFunction(insideOpaque(1));
  // One white light from the camera: the sphere's centre pixel faces it and the eye.
  const Eigen::Vector3f to_light(0, 0, -1);
  rc.setLight(SceneLight::fromFunction(
      [&](const Eigen::Vector3f& n) { return Eigen::Vector3f::Constant(std::max(0.0f, n.dot(to_light))); }, to_light,
      Eigen::Vector3f::Ones()));
  RenderOptions o;
  o.mode = RenderMode::IsoSurface;
  o.iso_value = 0;
  o.step_mm = 0.5;
  o.iso_colour = Eigen::Vector3f(0.5f, 0.25f, 1.0f);
  const RenderResult r = renderWith(rc, o);
  const cv::Vec4f centre = r.rgba.at<cv::Vec4f>(30, 40);  // half a pixel off the axis: n . l ~ 1
  const Material m;
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(centre[c], o.iso_colour[c] * (m.ambient + m.diffuse) + m.specular, 0.01);
  // Near the silhouette the normal turns away: darker.
  double t_in, t_out;
  int u = 40;
  while (sphereChord(pixelRay(smallCamera(), u + 1, 30), t_in, t_out)) ++u;
  EXPECT_LT(r.rgba.at<cv::Vec4f>(30, u - 1)[1], centre[1] - 0.1);
}

TEST(RayCaster, ShLightMatchesTheLightingLibrary) {
  marvis_lighting::ShCoefficients sh;
  sh.rgb[0] = Eigen::Vector3d(1.0, 0.8, 0.6);
  sh.rgb[1] = Eigen::Vector3d(0.3, 0.2, 0.1);
  sh.rgb[2] = Eigen::Vector3d(-0.2, 0.1, 0.4);
  sh.rgb[6] = Eigen::Vector3d(0.1, 0.05, -0.05);
  const marvis_lighting::DominantLight dominant = marvis_lighting::dominantLight(sh);
  const SceneLight light = sceneLightFromSh(sh, dominant);
  EXPECT_EQ(light.quadratic.size(), 9u);  // order-2 SH irradiance is a quadratic of the normal
  for (const Eigen::Vector3d n :
       {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.6, -0.48, 0.64), Eigen::Vector3d(-0.36, 0.48, -0.8)}) {
    const Eigen::Vector3d truth = marvis_lighting::irradiance(sh, n) / M_PI;
    EXPECT_LT((light.diffuseAt(n.cast<float>()).cast<double>() - truth).norm(), 1e-3 * truth.norm()) << n.transpose();
  }
  EXPECT_LT((light.dominant_direction.cast<double>() - dominant.direction).norm(), 1e-6);
}

// Directional and SH lights are clamped quadratics of the normal: evaluated exactly instead
// of through the table; other functions keep the table.
TEST(SceneLight, ClampedQuadraticsAreDetectedAndExact) {
  const Eigen::Vector3f l = Eigen::Vector3f(0.3f, -0.5f, -0.8f).normalized();
  const SceneLight directional = SceneLight::fromFunction(
      [&](const Eigen::Vector3f& n) {
        return Eigen::Vector3f(std::max(0.0f, n.dot(l)), 0.5f * std::max(0.0f, n.dot(l)), 0.0f);
      },
      l, Eigen::Vector3f::Ones());
  ASSERT_EQ(directional.quadratic.size(), 9u);
  const SceneLight quadratic = SceneLight::fromFunction(
      [](const Eigen::Vector3f& n) {
        return Eigen::Vector3f::Constant(0.4f + 0.3f * n.x() * n.z() + 0.2f * n.y() * n.y());
      },
      l, Eigen::Vector3f::Ones());
  ASSERT_EQ(quadratic.quadratic.size(), 9u);
  const SceneLight cubic = SceneLight::fromFunction(
      [](const Eigen::Vector3f& n) { return Eigen::Vector3f::Constant(0.5f + 0.4f * n.x() * n.x() * n.x()); }, l,
      Eigen::Vector3f::Ones());
  EXPECT_TRUE(cubic.quadratic.empty());
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3f n =
        Eigen::Vector3f(std::sin(0.7f * i), std::cos(1.3f * i), std::sin(2.1f * i + 1)).normalized();
    const float d = std::max(0.0f, n.dot(l));
    EXPECT_LT((directional.diffuseAt(n) - Eigen::Vector3f(d, 0.5f * d, 0)).norm(), 1e-4f) << n.transpose();
    EXPECT_NEAR(quadratic.diffuseAt(n).x(), 0.4f + 0.3f * n.x() * n.z() + 0.2f * n.y() * n.y(), 1e-4f);
    EXPECT_NEAR(cubic.diffuseAt(n).x(), 0.5f + 0.4f * n.x() * n.x() * n.x(), 0.02f);  // table, bilinear
  }
  EXPECT_EQ(SceneLight::headlight().quadratic.size(), 9u);
}

TEST(RayCaster, PreIntegrationTableMatchesAFineNumericalIntegral) {
  const TransferFunction tf = parseTransferFunction(
      "point 0 0 0 0 0\npoint 30 1 0.5 0 0.2\npoint 50 0 1 0 0.9\npoint 70 0.2 0.2 1 0.05\npoint 100 1 1 1 0.6\n");
  const double step = 2.0;
  const TfTables t = buildTfTables(tf, 0, 100, step, 256, 101, 64);
  // Reference: transmittance exp(-int tau) and int c tau T, trapezoid with 20000 pieces.
  auto reference = [&](double sf, double sb) {
    const int pieces = 20000;
    double optical = 0;
    Eigen::Vector3d colour = Eigen::Vector3d::Zero();
    auto tau = [&](double s) { return -std::log(1 - std::min(0.999999, double(tf.evaluate(s).w()))); };
    for (int i = 0; i < pieces; ++i) {
      const double x = (i + 0.5) / pieces, s = sf + (sb - sf) * x, dx = step / pieces;
      const double ts = tau(s);
      colour += std::exp(-(optical + 0.5 * ts * dx)) * ts * dx * tf.evaluate(s).head<3>().cast<double>();
      optical += ts * dx;
    }
    return Eigen::Vector4d(colour.x(), colour.y(), colour.z(), 1 - std::exp(-optical));
  };
  for (int f : {0, 12, 30, 41, 50, 77, 100})
    for (int b : {0, 5, 30, 50, 63, 100}) {
      const Eigen::Vector4d ref = reference(f, b);
      const Eigen::Vector4f got = t.preint[std::size_t(f) * 101 + b];
      EXPECT_LT((got.cast<double>() - ref).cwiseAbs().maxCoeff(), 2e-3) << f << " -> " << b;
    }
  // A constant segment has the opacity-corrected opacity 1 - (1 - a)^step.
  EXPECT_NEAR(t.preint[50 * 101 + 50].w(), 1 - std::pow(1 - tf.evaluate(50).w(), step), 1e-4);
}

TEST(RayCaster, PreIntegratedDvrOfTheSphereAgreesWithFineSampling) {
  RayCaster rc(sphere());
  // A thin shell (values -0.5..0.5, 1 mm of the sphere's surface): a coarse plain step hits
  // or misses it, pre-integration integrates it whole.
  rc.setTransferFunction(parseTransferFunction(
      "point -0.5 1 0.5 0.2 0\npoint -0.49 1 0.5 0.2 0.5\npoint 0.49 1 0.5 0.2 0.5\npoint 0.5 1 0.5 0.2 0\n"));
  RenderOptions fine;
  fine.step_mm = 0.1;
  RenderOptions coarse;
  coarse.step_mm = 2.0;
  coarse.pre_integrated = true;
  RenderOptions coarse_plain = coarse;
  coarse_plain.pre_integrated = false;
  const RenderResult rf = renderWith(rc, fine), rp = renderWith(rc, coarse), rn = renderWith(rc, coarse_plain);
  // Mean over the sphere's pixels (at the silhouette every method is off).
  auto meanError = [&](const cv::Mat& a) {
    cv::Mat d;
    cv::absdiff(a, rf.rgba, d);
    cv::Mat mask;
    cv::extractChannel(rf.rgba, mask, 3);
    return cv::mean(d, mask > 0)[3];
  };
  const double err_pre = meanError(rp.rgba), err_plain = meanError(rn.rgba);
  EXPECT_LT(err_pre, 0.01);
  EXPECT_GT(err_plain, 3 * err_pre);
}

TEST(RayCaster, GradientsMatchAnAnalyticField) {
  auto f = [](double x, double y, double z) { return float(0.5 * x * x + 2 * y - 0.25 * z * z + 0.1 * x * z); };
  RayCaster rc(field(24, f));
  for (const Eigen::Vector3f p :
       {Eigen::Vector3f(5.3f, 7.7f, 9.1f), Eigen::Vector3f(12, 3.5f, 18.25f), Eigen::Vector3f(20.9f, 11.1f, 2.6f)}) {
    const Eigen::Vector3f truth(p.x() + 0.1f * p.z(), 2.0f, -0.5f * p.z() + 0.1f * p.x());
    EXPECT_LT((rc.centralDifferenceGradient(p) - truth).norm(), 1e-4) << p.transpose();
    EXPECT_LT((rc.precomputedGradient(p) - truth).norm(), 2e-3) << p.transpose();  // int16 storage
  }
}

TEST(RayCaster, TricubicBSplineReproducesLinearAndQuadraticExactlyInside) {
  // The cubic B-spline reproduces linear functions, and maps x^2 to x^2 + 1/3 (its variance),
  // wherever its 4^3 taps lie inside the grid.
  RayCaster linear(field(16, [](double x, double y, double z) { return float(2 * x - y + 0.5 * z); }));
  RayCaster quadratic(field(16, [](double x, double y, double z) { return float(x * x + 0.5 * y * y - z * z); }));
  for (const Eigen::Vector3f p :
       {Eigen::Vector3f(1.0f, 1.0f, 1.0f), Eigen::Vector3f(3.3f, 7.9f, 12.5f), Eigen::Vector3f(13.99f, 2.01f, 6.5f)}) {
    EXPECT_NEAR(linear.sampleTricubic(p), 2 * p.x() - p.y() + 0.5f * p.z(), 1e-4);
    const float q = p.x() * p.x() + 0.5f * p.y() * p.y() - p.z() * p.z();
    EXPECT_NEAR(quadratic.sampleTricubic(p), q + (1 + 0.5f - 1) / 3.0f, 2e-4) << p.transpose();
    // Trilinear is off by f (1 - f) per axis there.
    if (p.y() != std::floor(p.y())) EXPECT_GT(std::abs(quadratic.sampleTrilinear(p) - q), 1e-3);
  }
  // At the border the replicated voxels break the reproduction: "inside" is a real condition.
  EXPECT_GT(std::abs(quadratic.sampleTricubic(Eigen::Vector3f(0, 5, 5)) - (0 + 12.5f - 25 + 0.5f / 3 - 1 / 3.0f)),
            0.05);
}

TEST(RayCaster, ClippingRemovesExactlyTheClippedHalf) {
  RayCaster rc(sphere());
  rc.setTransferFunction(insideOpaque(0.1f));
  RenderOptions o;
  o.step_mm = 0.25;
  const PinholeCamera cam = smallCamera();
  const RenderResult full = renderWith(rc, o);
  RenderOptions plane = o;
  plane.clip_planes.push_back({Eigen::Vector3d(1, 0, 0), -kCentre.x()});  // keep x >= centre
  RenderOptions box = o;
  box.clip_box = true;
  box.clip_min = Eigen::Vector3d(kCentre.x() / (kN - 1), 0, 0);  // the same half as a box
  for (const RenderOptions& clipped : {plane, box}) {
    const RenderResult r = renderWith(rc, clipped);
    int removed = 0, kept = 0;
    for (int v = 0; v < cam.height; ++v)
      for (int u = 0; u < cam.width; ++u) {
        // Rays stay on one side of the plane x = centre through the sphere (|z - 200| <= R).
        const Eigen::Vector3d ray = pixelRay(cam, u, v);
        const double x_near = ray.x() / ray.z() * (200 - kRadius), x_far = ray.x() / ray.z() * (200 + kRadius);
        const float a = r.rgba.at<cv::Vec4f>(v, u)[3], a_full = full.rgba.at<cv::Vec4f>(v, u)[3];
        if (x_near < -0.05 && x_far < -0.05) {
          EXPECT_EQ(a, 0.0f) << u << "," << v;
          removed += a_full > 0;
        } else if (x_near > 0.05 && x_far > 0.05) {
          EXPECT_NEAR(a, a_full, 1e-6) << u << "," << v;
          kept += a_full > 0;
        }
      }
    EXPECT_GT(removed, 300);
    EXPECT_GT(kept, 300);
  }
}

TEST(RayCaster, OcclusionOfTheClippedInteriorDiscardsRaysWhoseFirstHitWasClipped) {
  RayCaster rc(sphere());
  rc.setTransferFunction(insideOpaque(0.5f));
  RenderOptions o;
  o.step_mm = 0.25;
  // Keep the back half (z >= centre): the cut face looks at the camera.
  o.clip_planes.push_back({Eigen::Vector3d(0, 0, 1), -kCentre.z()});
  const RenderResult open = renderWith(rc, o);
  o.occlude_clipped_interior = true;
  const RenderResult occluded = renderWith(rc, o);
  const cv::Vec4f centre_open = open.rgba.at<cv::Vec4f>(30, 40), centre_occluded = occluded.rgba.at<cv::Vec4f>(30, 40);
  EXPECT_GT(centre_open[3], 0.99f);     // the cut face is opaque
  EXPECT_EQ(centre_occluded[3], 0.0f);  // its first hit (the front skin) was clipped away
  // The cut at the centre's depth; accumulated opacity reaches 0.5 at the fourth 0.25 mm sample.
  EXPECT_NEAR(open.depth.at<float>(30, 40), 0.2 + 0.75e-3, 0.05e-3);
}

TEST(RayCaster, ContextPreservingWithKappaTZeroIsLitDvr) {
  // A Gaussian blob: the gradient vanishes at its centre and peaks at one sigma.
  RayCaster rc(field(kN, [](double x, double y, double z) {
    return float(100 * std::exp(-(Eigen::Vector3d(x, y, z) - kCentre).squaredNorm() / 200.0));
  }));
  rc.setTransferFunction(parseTransferFunction("point 9.9 1 0.5 0.2 0\npoint 10 1 0.5 0.2 0.05\n"));
  RenderOptions lit;
  lit.lighting = true;
  lit.step_mm = 0.5;
  RenderOptions context = lit;
  context.mode = RenderMode::ContextPreserving;
  context.kappa_t = 0;
  EXPECT_LT(maxAbsDiff(renderWith(rc, context).rgba, renderWith(rc, lit).rgba), 1e-5);
  // With kappa_t > 0 the well-lit, low-gradient front fades: less opacity at the centre.
  context.kappa_t = 20;
  context.kappa_s = 0.5f;
  EXPECT_LT(renderWith(rc, context).rgba.at<cv::Vec4f>(30, 40)[3],
            renderWith(rc, lit).rgba.at<cv::Vec4f>(30, 40)[3] - 0.05f);
}

TEST(RayCaster, BadInputGivesClearErrors) {
  Volume flat = field(4, [](double, double, double) { return 0.0f; });
  flat.size.z() = 1;
  flat.data.resize(16);
  EXPECT_THROW(RayCaster bad(flat), std::invalid_argument);
  RayCaster rc(sphere());
  RenderResult r;
  EXPECT_THROW(rc.render(smallCamera(), poseInFront(), RenderOptions(), r), std::logic_error);  // no TF yet
  rc.setTransferFunction(insideOpaque(0.1f));
  PinholeCamera bad_cam = smallCamera();
  bad_cam.fx = 0;
  EXPECT_THROW(rc.render(bad_cam, poseInFront(), RenderOptions(), r), std::invalid_argument);
  EXPECT_THROW(parseTransferFunction("point 0 2 0 0 0\n"), TransferFunctionError);
  EXPECT_THROW(parseTransferFunction("pont 0 0 0 0 0\n"), TransferFunctionError);
  EXPECT_THROW(parseTransferFunction("name empty\n"), TransferFunctionError);
}

TEST(RayCaster, IsoSurfaceSkippingDoesNotChangeTheImage) {
  RayCaster rc(sphere());
  rc.setTransferFunction(insideOpaque(1));
  RenderOptions o;
  o.mode = RenderMode::IsoSurface;
  o.iso_value = 0;
  o.step_mm = 0.5;
  o.empty_space_skipping = false;
  const RenderResult plain = renderWith(rc, o);
  o.empty_space_skipping = true;
  const RenderResult skipped = renderWith(rc, o);
  EXPECT_EQ(maxAbsDiff(plain.rgba, skipped.rgba), 0.0);
  cv::Mat a = plain.depth.clone(), b = skipped.depth.clone();
  cv::patchNaNs(a, -1);
  cv::patchNaNs(b, -1);
  EXPECT_EQ(maxAbsDiff(a, b), 0.0);
}

// Empty-space skipping (ray start bounds, occupancy cells, block leaps) must not change the
// picture in any mode: a lumpy field with thin visible shells, seen obliquely.
TEST(RayCaster, SkippingDoesNotChangeAnyModeOnALumpyField) {
  RayCaster rc(field(kN, [](double x, double y, double z) {
    const double r = (Eigen::Vector3d(x, y, z) - kCentre).norm();
    return float(100 * std::sin(0.35 * x) * std::cos(0.27 * y) + 60 * std::sin(0.41 * z + 0.3 * x) + 400 - 12 * r);
  }));
  // Two thin visible bands, as a skin and a bone preset make.
  rc.setTransferFunction(
      parseTransferFunction("point -1000 1 1 1 0\npoint 150 1 1 1 0\npoint 170 1 0.8 0.6 0.6\npoint 190 1 1 1 0\n"
                            "point 260 1 1 1 0\npoint 280 0.9 0.9 1 0.9\npoint 1000 1 1 1 0.9\n"));
  PinholeCamera cam = smallCamera();
  Eigen::Isometry3d pose = poseInFront();
  pose.linear() = (Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()))
                      .toRotationMatrix();
  pose.translation() = Eigen::Vector3d(0, 0, 0.2) - pose.linear() * kCentre * 1e-3;
  struct Case {
    const char* name;
    void (*set)(RenderOptions&);
    double tolerance;  // pre-integrated lookups interpolate into neighbouring table bins
  };
  const Case cases[] = {
      {"dvr", [](RenderOptions&) {}, 0.0},
      {"lit", [](RenderOptions& o) { o.lighting = true; }, 0.0},
      {"tricubic", [](RenderOptions& o) { o.tricubic = true; }, 0.0},
      {"preint", [](RenderOptions& o) { o.pre_integrated = true; }, 2e-3},
      // Samples 2.5 voxels apart: a segment may cross a visible band between two transparent
      // samples' voxels.
      {"preint_long_steps",
       [](RenderOptions& o) {
         o.pre_integrated = true;
         o.step_mm = 2.5;
       },
       2e-3},
      {"preint_tricubic",
       [](RenderOptions& o) {
         o.pre_integrated = o.tricubic = true;
         o.step_mm = 1.5;
       },
       2e-3},
      {"preint_lit_no_termination",
       [](RenderOptions& o) {
         o.pre_integrated = o.lighting = true;
         o.early_termination = false;
       },
       2e-3},
      {"cpvr", [](RenderOptions& o) { o.mode = RenderMode::ContextPreserving; }, 0.0},
      {"iso",
       [](RenderOptions& o) {
         o.mode = RenderMode::IsoSurface;
         o.iso_value = 170;
       },
       0.0},
  };
  for (const Case& c : cases) {
    RenderOptions o;
    o.step_mm = 0.7;
    c.set(o);
    o.empty_space_skipping = false;
    RenderResult plain, skipped;
    rc.render(cam, pose, o, plain);
    o.empty_space_skipping = true;
    rc.render(cam, pose, o, skipped);
    EXPECT_LE(maxAbsDiff(plain.rgba, skipped.rgba), c.tolerance) << c.name;
    EXPECT_GT(cv::mean(plain.rgba)[3], 0.05) << c.name << ": the field should be visible";
    cv::Mat a = plain.depth.clone(), b = skipped.depth.clone();
    cv::patchNaNs(a, -1);
    cv::patchNaNs(b, -1);
    EXPECT_LE(maxAbsDiff(a, b), c.tolerance > 0 ? 0.01 : 0.0) << c.name;
  }
  // One transparent interval (below 150): long pre-integrated steps need no wider ranges.
  rc.setTransferFunction(
      parseTransferFunction("point -1000 1 1 1 0\npoint 150 1 1 1 0\npoint 170 1 0.8 0.6 0.3\n"
                            "point 1000 1 1 1 0.9\n"));
  RenderOptions o;
  o.pre_integrated = true;
  o.step_mm = 2.5;
  o.early_termination = false;
  o.empty_space_skipping = false;
  RenderResult plain, skipped;
  rc.render(cam, pose, o, plain);
  o.empty_space_skipping = true;
  rc.render(cam, pose, o, skipped);
  EXPECT_LE(maxAbsDiff(plain.rgba, skipped.rgba), 2e-3) << "preint, one transparent interval";
  EXPECT_GT(cv::mean(plain.rgba)[3], 0.05);
}

TEST(RenderSetup, PresetsLoadAndTheHeadViewLooksAtTheFaceUpright) {
  for (const char* name : {"ct_skin", "ct_bone", "ct_soft_tissue", "mr_skin", "mr_brain"}) {
    const TransferFunction tf = readTransferFunction(presetFile(MARVIS_RENDER_PRESETS, name));
    EXPECT_EQ(tf.name, name);
    EXPECT_TRUE(tf.has_iso) << name;
    EXPECT_GT(tf.points.back().opacity, 0.5f) << name;
  }
  Volume v = sphere();
  v.origin = Eigen::Vector3d(-10, 20, 5);
  HeadView view;  // LPS: face towards -y, crown towards +z
  view.distance_m = 0.3;
  const Eigen::Isometry3d pose = cameraFromVolume(v, view);
  const Eigen::Vector3d centre_mm = v.indexToPhysical() * Eigen::Vector3d::Constant(31.5);
  EXPECT_LT((pose * (centre_mm * 1e-3) - Eigen::Vector3d(0, 0, 0.3)).norm(), 1e-9);
  EXPECT_LT((pose.linear() * Eigen::Vector3d(0, -1, 0) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-9);  // face to camera
  EXPECT_LT((pose.linear() * Eigen::Vector3d(0, 0, 1) - Eigen::Vector3d(0, -1, 0)).norm(), 1e-9);   // crown up
  EXPECT_LT((pose.linear() * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(1, 0, 0)).norm(),
            1e-9);  // patient's left on the right
  RenderOptions o;
  EXPECT_THROW(applyModeName("volume", o), std::invalid_argument);
  applyModeName("preint_lit", o);
  EXPECT_TRUE(o.pre_integrated && o.lighting && o.mode == RenderMode::Dvr);
}
