// Focus + context compositing against known answers on small synthetic images: a sphere of
// known curvature (CAM), a disc whose contour is known (smooth contours), a background whose
// blend is known (visible background), a hand-sized block in front of a plane (occlusion).
#include "marvis_render/compositing.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <random>

namespace marvis_render {
namespace {

constexpr int W = 160, H = 120;
const PinholeCamera kCamera{160, 120, 200, 200, 79.5, 59.5};

cv::Mat solid(int type, const cv::Scalar& value) { return cv::Mat(H, W, type, value); }

// A disc of the volume (opaque grey `level`) of radius r around the image centre.
cv::Mat volumeDisc(double r, uchar level = 200, uchar alpha = 255) {
  cv::Mat v = solid(CV_8UC4, cv::Scalar(0, 0, 0, 0));
  cv::circle(v, cv::Point(W / 2, H / 2), int(r), cv::Scalar(level, level, level, alpha), cv::FILLED);
  return v;
}

// Depth (m) of a sphere of radius R whose centre lies on the optical axis at distance d.
cv::Mat sphereDepth(double R, double d) {
  cv::Mat z = solid(CV_32FC1, cv::Scalar(0));
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const Eigen::Vector3d ray = Eigen::Vector3d((u - kCamera.cx) / kCamera.fx, (v - kCamera.cy) / kCamera.fy, 1);
      // |t ray - c|^2 = R^2 with c = (0, 0, d).
      const double a = ray.squaredNorm(), b = -2 * d, c = d * d - R * R;
      const double disc = b * b - 4 * a * c;
      if (disc < 0) continue;
      z.at<float>(v, u) = float((-b - std::sqrt(disc)) / (2 * a));  // depth = t (ray's z is 1)
    }
  return z;
}

TEST(Compositing, TechniqueNamesRoundTripAndUnknownOnesAreRefused) {
  for (Technique t : {Technique::Blend, Technique::Cam, Technique::SmoothContours, Technique::VisibleBackgroundCt,
                      Technique::VisibleBackgroundMri})
    EXPECT_EQ(techniqueFromName(techniqueName(t)), t);
  try {
    techniqueFromName("xray");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("smooth_contours"), std::string::npos) << e.what();
  }
}

TEST(Compositing, BlendIsTheVolumeOverTheCameraImage) {
  CompositingFrame f;
  f.colour = solid(CV_8UC3, cv::Scalar(100, 50, 0));
  f.volume = solid(CV_8UC4, cv::Scalar(200, 250, 40, 0));
  f.volume(cv::Rect(10, 10, 20, 20)).setTo(cv::Scalar(200, 250, 40, 255));
  f.volume(cv::Rect(40, 10, 20, 20)).setTo(cv::Scalar(200, 250, 40, 128));
  Compositor compositor;
  CompositingResult out;
  compositor.compose(f, kCamera, CompositingParams{}, out);
  EXPECT_EQ(out.image.at<cv::Vec3b>(15, 15), cv::Vec3b(200, 250, 40));
  const double a = 128 / 255.0;
  const cv::Vec3b half = out.image.at<cv::Vec3b>(15, 45);
  EXPECT_NEAR(half[0], a * 200 + (1 - a) * 100, 1);
  EXPECT_NEAR(half[1], a * 250 + (1 - a) * 50, 1);
  EXPECT_NEAR(half[2], a * 40, 1);
  EXPECT_EQ(out.image.at<cv::Vec3b>(80, 120), cv::Vec3b(100, 50, 0));  // no volume: the camera
  // No volume image this frame: the camera image as it is.
  f.volume.release();
  compositor.compose(f, kCamera, CompositingParams{}, out);
  EXPECT_EQ(cv::norm(out.image, f.colour, cv::NORM_INF), 0);
}

TEST(Compositing, SmoothContoursPeakAtTheDiscsContourAndVanishAwayFromIt) {
  const double r = 40;
  SmoothContourParams p;  // t_b 0.1, order 3, sigma 3 px
  const cv::Mat alpha = smoothContourAlpha(volumeDisc(r), p);
  const double sigma_eff = p.sigma_px * std::sqrt(3.0);
  // On the contour (in all four directions) about 1, the same each way.
  for (const cv::Point2d dir : {cv::Point2d(1, 0), cv::Point2d(-1, 0), cv::Point2d(0, 1), cv::Point2d(0, -1)}) {
    const cv::Point at(int(W / 2 + dir.x * (r - 0.5)), int(H / 2 + dir.y * (r - 0.5)));
    EXPECT_NEAR(alpha.at<float>(at), 0.95, 0.08) << at;
    // Four effective sigmas inside and outside (or the image's edge, which is nearer vertically:
    // ASan found the test reading a row below the image): nothing.
    const cv::Point in(int(W / 2 + dir.x * (r - 4 * sigma_eff)), int(H / 2 + dir.y * (r - 4 * sigma_eff)));
    const cv::Point out(std::clamp(int(W / 2 + dir.x * (r + 4 * sigma_eff)), 0, W - 1),
                        std::clamp(int(H / 2 + dir.y * (r + 4 * sigma_eff)), 0, H - 1));
    EXPECT_LT(alpha.at<float>(in), 0.01) << in;
    EXPECT_LT(alpha.at<float>(out), 0.01) << out;
  }
  EXPECT_LT(alpha.at<float>(H / 2, W / 2), 1e-4);
  // A dim volume below the threshold has no contour.
  EXPECT_EQ(cv::countNonZero(smoothContourAlpha(volumeDisc(r, 20), p)), 0);
}

TEST(Compositing, WcChoosesBetweenTheContourRenderedAndSmoothedAway) {
  CompositingFrame f;
  f.colour = solid(CV_8UC3, cv::Scalar(0, 0, 255));
  f.volume = volumeDisc(40);
  Compositor compositor;
  CompositingParams p;
  p.technique = Technique::SmoothContours;
  CompositingResult plain, rendered, smoothed;
  compositor.compose(f, kCamera, CompositingParams{}, plain);
  p.contours.w_c = 0;
  compositor.compose(f, kCamera, p, rendered);
  EXPECT_EQ(cv::norm(rendered.image, plain.image, cv::NORM_INF), 0);  // w_c = 0: the contours rendered
  p.contours.w_c = 20;
  compositor.compose(f, kCamera, p, smoothed);
  const cv::Point edge(W / 2 + 39, H / 2), centre(W / 2, H / 2);
  EXPECT_EQ(smoothed.image.at<cv::Vec3b>(edge), cv::Vec3b(0, 0, 255));        // the real image at the contour
  EXPECT_EQ(smoothed.image.at<cv::Vec3b>(centre), cv::Vec3b(200, 200, 200));  // the volume inside
  EXPECT_GT(smoothed.beta.at<float>(edge), 0.99);
}

TEST(Compositing, CurvatureOfASphereIsOneOverItsRadiusAndOfAPlaneZero) {
  const double R = 0.08;
  const cv::Mat k = surfaceCurvature(sphereDepth(R, 0.6), kCamera, 2);
  std::vector<float> centre;
  for (int v = H / 2 - 10; v <= H / 2 + 10; ++v)
    for (int u = W / 2 - 10; u <= W / 2 + 10; ++u) centre.push_back(k.at<float>(v, u));
  std::nth_element(centre.begin(), centre.begin() + centre.size() / 2, centre.end());
  EXPECT_NEAR(centre[centre.size() / 2], 1 / R, 0.03 / R);
  // A tilted plane: no curvature.
  cv::Mat plane = solid(CV_32FC1, cv::Scalar(0));
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) plane.at<float>(v, u) = float(0.7 / (1 + 0.3 * (u - kCamera.cx) / kCamera.fx));
  const cv::Mat kp = surfaceCurvature(plane, kCamera, 2);
  double max_k = 0;
  cv::minMaxLoc(kp(cv::Rect(10, 10, W - 20, H - 20)), nullptr, &max_k);
  EXPECT_LT(max_k, 0.05);
}

TEST(Compositing, CamShowsTheVolumeAtTheFocusAndTheRealImageBeyondItsRadius) {
  const double R = 0.08, d = 0.6;
  CompositingFrame f;
  f.colour = solid(CV_8UC3, cv::Scalar(10, 10, 10));
  f.volume = solid(CV_8UC4, cv::Scalar(250, 0, 0, 255));
  f.reference_depth = sphereDepth(R, d);
  f.volume.setTo(cv::Scalar(0, 0, 0, 0), f.reference_depth <= 0);
  CompositingParams p;
  p.technique = Technique::Cam;
  p.cam.radius_m = 0.05;
  p.cam.curvature_scale_m = 0.0;  // the falloff alone first
  p.cam.incidence_weight = 0.0;
  Compositor compositor;
  CompositingResult out;
  compositor.compose(f, kCamera, p, out);
  ASSERT_TRUE(out.focus);  // the line of sight meets the sphere's front
  EXPECT_NEAR(out.focus->z(), d - R, 1e-3);
  EXPECT_NEAR(out.beta.at<float>(H / 2, W / 2), 0, 0.01);
  EXPECT_EQ(out.image.at<cv::Vec3b>(H / 2, W / 2), cv::Vec3b(250, 0, 0));
  // A skin point 5 cm from the focus or more: the real image.
  const int u_far = W / 2 + int(std::ceil(0.055 / (d - R) * kCamera.fx));
  ASSERT_GT(f.reference_depth.at<float>(H / 2, u_far), 0);
  EXPECT_EQ(out.beta.at<float>(H / 2, u_far), 1.0f);
  EXPECT_EQ(out.image.at<cv::Vec3b>(H / 2, u_far), cv::Vec3b(10, 10, 10));
  // Half the radius away, falloff exponent 2: beta = 1/4.
  const Eigen::Vector3d target = *out.focus + Eigen::Vector3d(0.025, 0, 0);
  const int u_half = int(std::lround(kCamera.cx + target.x() / target.z() * kCamera.fx));
  const float z = f.reference_depth.at<float>(H / 2, u_half);
  const double dist =
      (Eigen::Vector3d((u_half - kCamera.cx) / kCamera.fx * z, 0.5 / kCamera.fy * z, z) - *out.focus).norm();
  EXPECT_NEAR(out.beta.at<float>(H / 2, u_half), std::pow(dist / 0.05, 2), 0.02);

  // Curvature: 1 / R = 12.5 per metre times 0.04 m = 0.5 at the focus.
  p.cam.curvature_scale_m = 0.04;
  compositor.compose(f, kCamera, p, out);
  EXPECT_NEAR(out.beta.at<float>(H / 2, W / 2), 0.5, 0.03);
  // A focus set by the user moves the window.
  p.cam.curvature_scale_m = 0;
  p.cam.focus = Eigen::Vector3d(0.04, 0, d - std::sqrt(R * R - 0.04 * 0.04));
  compositor.compose(f, kCamera, p, out);
  EXPECT_EQ(out.beta.at<float>(H / 2, W / 2 - int(0.05 / (d - R) * kCamera.fx)), 1.0f);
  const int u_focus = int(std::lround(kCamera.cx + p.cam.focus->x() / p.cam.focus->z() * kCamera.fx));
  EXPECT_LT(out.beta.at<float>(H / 2, u_focus), 0.02);
}

// A plane 0.7 m away with Kinect noise, a 30 x 24 px "hand" at 0.45 m with holes in its
// depth, and speckle: isolated pixels that depth noise throws forward.
struct OcclusionScene {
  cv::Mat reference, live, hand;
  OcclusionScene() {
    std::mt19937 rng(3);
    std::normal_distribution<float> noise(0, 0.0015f);
    reference = solid(CV_32FC1, cv::Scalar(0.7));
    live = solid(CV_32FC1, cv::Scalar(0));
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) live.at<float>(v, u) = 0.7f + noise(rng);
    hand = solid(CV_8UC1, cv::Scalar(0));
    const cv::Rect box(60, 40, 30, 24);
    hand(box).setTo(255);
    live(box).setTo(0.45);
    live.at<float>(50, 70) = 0, live.at<float>(51, 70) = 0, live.at<float>(55, 80) = 0;  // holes
    std::uniform_int_distribution<int> uu(0, W - 1), vv(0, H - 1);
    for (int i = 0; i < 40; ++i) {
      const int u = uu(rng), v = vv(rng);
      if (!hand.at<uchar>(v, u)) live.at<float>(v, u) = 0.6f;  // speckle 10 cm forward
    }
    reference(cv::Rect(0, 0, 10, H)).setTo(0);  // no model here: never an occluder
    live(cv::Rect(0, 0, 10, H)).setTo(0.3);
  }
};

double iou(const cv::Mat& a, const cv::Mat& b) {
  const double inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
  return uni > 0 ? inter / uni : 1.0;
}

TEST(Compositing, OccludersInFrontOfTheModelAreFoundWithoutSpeckleOrHoles) {
  const OcclusionScene s;
  OcclusionParams p;
  p.grow_px = 0;
  const cv::Mat mask = occluderMask(s.reference, s.live, p);
  EXPECT_GT(iou(mask, s.hand), 0.97);
  EXPECT_LE(cv::countNonZero(s.hand & ~mask), 4);  // the holes filled; the opening rounds the 4 corners
  // Grown by a pixel all round (the colour image's edge of the occluder).
  p.grow_px = 1;
  cv::Mat grown;
  cv::dilate(s.hand, grown, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(3, 3)));
  EXPECT_GT(iou(occluderMask(s.reference, s.live, p), grown), 0.97);
  // The same in millimetres (CV_16UC1).
  cv::Mat mm;
  s.live.convertTo(mm, CV_16UC1, 1000);
  EXPECT_GT(iou(occluderMask(s.reference, mm, p), grown), 0.97);
  // Without cleaning, the speckle shows: the cleaning is what removes it.
  OcclusionParams raw;
  raw.open_px = raw.close_px = raw.grow_px = 0;
  raw.min_area_px = 0;
  raw.margin_m = 0.01;
  EXPECT_GT(cv::countNonZero(occluderMask(s.reference, s.live, raw) & ~s.hand), 20);
}

TEST(Compositing, AMovingOccluderIsPlacedBetweenTheDepthFramesAroundTheColourImage) {
  cv::Mat before = solid(CV_8UC1, cv::Scalar(0)), after = before.clone(), between = before.clone();
  cv::rectangle(before, cv::Rect(40, 40, 30, 24), 255, cv::FILLED);
  cv::rectangle(after, cv::Rect(52, 40, 30, 24), 255, cv::FILLED);    // 12 px to the right
  cv::rectangle(between, cv::Rect(44, 40, 30, 24), 255, cv::FILLED);  // a third of the way
  const cv::Mat m = interpolateMasks(before, after, 1.0 / 3.0);
  EXPECT_GT(iou(m, between), 0.9);
  EXPECT_LT(iou(before, between), 0.8);
  EXPECT_EQ(cv::countNonZero(interpolateMasks(before, after, 0) != before), 0);
  EXPECT_EQ(cv::countNonZero(interpolateMasks(before, after, 1) != after), 0);

  // A hand reaching past the model's edge (x < 40), with a gap between two fingers that shows
  // its motion: moved by a third, and the edge it covers in both frames stays covered.
  cv::Mat region = solid(CV_8UC1, cv::Scalar(0));
  region(cv::Rect(40, 0, region.cols - 40, region.rows)).setTo(255);
  auto hand = [&](int x0) {
    cv::Mat m = solid(CV_8UC1, cv::Scalar(0));
    cv::rectangle(m, cv::Rect(x0, 30, 40, 30), 255, cv::FILLED);
    cv::rectangle(m, cv::Rect(x0 + 30, 30, 4, 20), 0, cv::FILLED);  // the gap between two fingers
    return cv::Mat(m & region);
  };
  const cv::Mat reaching = interpolateMasks(hand(20), hand(32), 1.0 / 3.0, region);
  EXPECT_GT(iou(reaching, hand(24)), 0.97);
  EXPECT_EQ(cv::countNonZero(reaching(cv::Rect(40, 30, 4, 30))), 4 * 30);  // the edge stays covered
  EXPECT_EQ(cv::countNonZero(reaching(cv::Rect(54, 30, 4, 20))), 0);       // the gap moved with the hand
  EXPECT_THROW(interpolateMasks(before, after, 0.5, cv::Mat(5, 5, CV_8UC1)), std::invalid_argument);

  // Through compose(): the live depth before and after, the colour image a third between.
  const OcclusionScene s;
  CompositingFrame f;
  f.colour = solid(CV_8UC3, cv::Scalar(30, 60, 90));
  f.volume = solid(CV_8UC4, cv::Scalar(220, 220, 220, 255));
  f.reference_depth = s.reference;
  f.live_depth = solid(CV_32FC1, cv::Scalar(0.7));
  f.live_depth.setTo(0.45, before);
  f.live_depth_after = solid(CV_32FC1, cv::Scalar(0.7));
  f.live_depth_after.setTo(0.45, after);
  f.live_weight = 1.0 / 3.0;
  CompositingParams p;
  p.occlusion.grow_px = 0;
  Compositor compositor;
  CompositingResult out;
  compositor.compose(f, kCamera, p, out);
  EXPECT_GT(iou(out.occlusion, between), 0.9);
}

TEST(Compositing, EveryTechniqueShowsTheRealImageOnTheOccluder) {
  const OcclusionScene s;
  CompositingFrame f;
  f.colour = solid(CV_8UC3, cv::Scalar(30, 60, 90));
  f.volume = solid(CV_8UC4, cv::Scalar(220, 220, 220, 255));
  f.reference_depth = s.reference;
  f.live_depth = s.live;
  f.background = solid(CV_8UC3, cv::Scalar(0, 255, 0));
  f.subtraction = solid(CV_8UC1, cv::Scalar(255));
  Compositor compositor;
  for (Technique t : {Technique::Blend, Technique::Cam, Technique::SmoothContours, Technique::VisibleBackgroundCt,
                      Technique::VisibleBackgroundMri}) {
    CompositingParams p;
    p.technique = t;
    p.cam.radius_m = 10;      // CAM's window over the whole plane
    p.occlusion.grow_px = 1;  // gives back the box's corners that the opening rounds
    CompositingResult out;
    compositor.compose(f, kCamera, p, out);
    cv::Mat shows_real;
    cv::inRange(out.image, cv::Scalar(30, 60, 90), cv::Scalar(30, 60, 90), shows_real);
    EXPECT_EQ(cv::countNonZero(s.hand & ~shows_real), 0) << techniqueName(t);
    EXPECT_GT(iou(out.occlusion, s.hand), 0.85) << techniqueName(t);
    EXPECT_NE(out.image.at<cv::Vec3b>(100, 120), cv::Vec3b(30, 60, 90)) << techniqueName(t);  // not occluded
    // Occlusion off: the volume (or the background) covers the hand too.
    p.occlusion.enabled = false;
    compositor.compose(f, kCamera, p, out);
    EXPECT_NE(out.image.at<cv::Vec3b>(52, 75), cv::Vec3b(30, 60, 90)) << techniqueName(t);
  }
}

TEST(Compositing, WhereTheModelHasNoDepthTheOccluderIsInFrontOfTheDrawnVolume) {
  const OcclusionScene s;
  CompositingFrame f;
  f.colour = solid(CV_8UC3, cv::Scalar(30, 60, 90));
  f.volume = solid(CV_8UC4, cv::Scalar(220, 220, 220, 255));
  f.live_depth = s.live;
  f.reference_depth = s.reference.clone();
  f.reference_depth(cv::Rect(60, 40, 15, 24)).setTo(0);  // a hole in the model behind half the hand
  f.volume_depth = s.reference.clone();                  // the drawn skin, where the model would be
  Compositor compositor;
  CompositingResult out;
  CompositingParams p;
  p.occlusion.grow_px = 0;
  compositor.compose(f, kCamera, p, out);
  EXPECT_GT(iou(out.occlusion, s.hand), 0.85);
  f.volume_depth.release();  // without the volume's depth that half is lost
  compositor.compose(f, kCamera, p, out);
  EXPECT_LT(iou(out.occlusion, s.hand), 0.65);
}

TEST(Compositing, VisibleBackgroundOnCtBlendsSoftTissueWithTheBackground) {
  CompositingFrame f;
  f.colour = solid(CV_8UC3, cv::Scalar(90, 90, 90));
  f.background = solid(CV_8UC3, cv::Scalar(0, 0, 200));
  f.volume = solid(CV_8UC4, cv::Scalar(0, 0, 0, 0));
  f.volume(cv::Rect(20, 20, 20, 20)).setTo(cv::Scalar(102, 102, 102, 255));  // soft tissue: grey 0.4
  f.volume(cv::Rect(60, 20, 20, 20)).setTo(cv::Scalar(230, 230, 230, 255));  // bone: grey 0.9
  f.reference_depth = solid(CV_32FC1, cv::Scalar(0.7));
  f.reference_depth(cv::Rect(100, 0, 60, H)).setTo(0);  // outside the model
  f.volume(cv::Rect(110, 20, 20, 20)).setTo(cv::Scalar(230, 230, 230, 255));
  CompositingParams p;
  p.technique = Technique::VisibleBackgroundCt;
  p.background.w_gray_level = 0.5;
  p.background.dilate_px = 0;
  Compositor compositor;
  CompositingResult out;
  compositor.compose(f, kCamera, p, out);
  const double g = 102 / 255.0;
  const cv::Vec3b soft = out.image.at<cv::Vec3b>(30, 30);
  EXPECT_NEAR(soft[0], (1 - g) * 102, 1);
  EXPECT_NEAR(soft[2], g * 200 + (1 - g) * 102, 1);
  EXPECT_EQ(out.image.at<cv::Vec3b>(30, 70), cv::Vec3b(230, 230, 230));  // bone above w_grayLevel: the volume
  EXPECT_EQ(out.image.at<cv::Vec3b>(80, 30), cv::Vec3b(90, 90, 90));     // outside the mask: real
  EXPECT_EQ(out.image.at<cv::Vec3b>(30, 120), cv::Vec3b(90, 90, 90));    // no model: real
  p.background.w_gray_level = 0;                                         // nothing blended: the volume
  compositor.compose(f, kCamera, p, out);
  EXPECT_EQ(out.image.at<cv::Vec3b>(30, 30), cv::Vec3b(102, 102, 102));
}

TEST(Compositing, VisibleBackgroundOnMriShowsTheBackgroundWhereTheClippedModelHasNoVolume) {
  CompositingFrame f;
  f.colour = solid(CV_8UC3, cv::Scalar(90, 90, 90));
  f.background = solid(CV_8UC3, cv::Scalar(0, 0, 200));
  f.volume = solid(CV_8UC4, cv::Scalar(0, 0, 0, 0));
  f.volume(cv::Rect(20, 20, 10, 20)).setTo(cv::Scalar(150, 40, 40, 255));
  f.reference_depth = solid(CV_32FC1, cv::Scalar(0.7));
  f.subtraction = solid(CV_8UC1, cv::Scalar(0));
  f.subtraction(cv::Rect(20, 20, 40, 20)).setTo(255);
  CompositingParams p;
  p.technique = Technique::VisibleBackgroundMri;
  p.background.dilate_px = 0;
  Compositor compositor;
  CompositingResult out;
  compositor.compose(f, kCamera, p, out);
  EXPECT_EQ(out.image.at<cv::Vec3b>(30, 25), cv::Vec3b(150, 40, 40));  // data: the volume
  EXPECT_EQ(out.image.at<cv::Vec3b>(30, 45), cv::Vec3b(0, 0, 200));    // clipped, no data: background
  EXPECT_EQ(out.image.at<cv::Vec3b>(80, 45), cv::Vec3b(90, 90, 90));   // not clipped: real
}

TEST(Compositing, TheModelsDepthIsDilatedOnItsContoursOnly) {
  cv::Mat d = solid(CV_32FC1, cv::Scalar(0));
  d(cv::Rect(40, 40, 40, 40)).setTo(0.7);
  d.at<float>(60, 60) = 0.6f;
  d.at<float>(50, 50) = std::nanf("");
  const cv::Mat g = dilateOnContours(d, 3);
  EXPECT_FLOAT_EQ(g.at<float>(60, 60), 0.6f);  // the model's own depth kept
  EXPECT_FLOAT_EQ(g.at<float>(60, 38), 0.7f);  // grown by up to 3 px
  EXPECT_FLOAT_EQ(g.at<float>(50, 50), 0.7f);  // a hole filled
  EXPECT_EQ(g.at<float>(60, 35), 0.0f);
}

TEST(Compositing, BadInputIsRefusedSayingWhy) {
  Compositor compositor;
  CompositingResult out;
  CompositingFrame f;
  auto expectError = [&](const CompositingParams& p, const std::string& words) {
    try {
      compositor.compose(f, kCamera, p, out);
      FAIL() << "no exception for " << words;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  expectError(CompositingParams{}, "colour image");
  f.colour = solid(CV_8UC3, cv::Scalar(0));
  f.volume = cv::Mat(H / 2, W, CV_8UC4, cv::Scalar(0));
  expectError(CompositingParams{}, "volume image is 160x60");
  f.volume = solid(CV_8UC3, cv::Scalar(0));
  expectError(CompositingParams{}, "CV_8UC4");
  f.volume = solid(CV_8UC4, cv::Scalar(0));
  f.live_depth = solid(CV_8UC1, cv::Scalar(0));
  expectError(CompositingParams{}, "live depth");
  f.live_depth.release();
  CompositingParams vb;
  vb.technique = Technique::VisibleBackgroundCt;
  expectError(vb, "background");
  f.background = solid(CV_8UC3, cv::Scalar(0));
  vb.technique = Technique::VisibleBackgroundMri;
  expectError(vb, "subtraction mask");
}

TEST(Compositing, TheBackgroundIsTheMeanOfItsFrames) {
  BackgroundAverager avg(3);
  EXPECT_TRUE(avg.mean().empty());
  for (int level : {10, 20, 40}) avg.add(solid(CV_8UC3, cv::Scalar(level, 2 * level, 100)));
  EXPECT_TRUE(avg.done());
  EXPECT_EQ(avg.mean().at<cv::Vec3b>(5, 5), cv::Vec3b(23, 47, 100));
  EXPECT_THROW(avg.add(cv::Mat(10, 10, CV_8UC3)), std::invalid_argument);
  EXPECT_THROW(avg.add(solid(CV_8UC1, cv::Scalar(0))), std::invalid_argument);
}

}  // namespace
}  // namespace marvis_render
