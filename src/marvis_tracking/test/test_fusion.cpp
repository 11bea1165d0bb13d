// TSDF integration, ray casting, marching cubes and ICP against analytic answers.
#include "marvis_tracking/icp.hpp"
#include "marvis_tracking/marching_cubes.hpp"
#include "marvis_tracking/surface_splatting.hpp"
#include "marvis_tracking/tsdf_volume.hpp"
#include "synthetic_scene.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <utility>

using namespace marvis_tracking;
using namespace marvis_tracking::test;

namespace {

// Head-like body facing the camera (model x towards the camera, z up) at 0.6 m.
Eigen::Isometry3f facing(const Eigen::Vector3f& t = Eigen::Vector3f(0, 0, 0.6f)) {
  Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
  T.linear().col(0) = Eigen::Vector3f(0, 0, -1);
  T.linear().col(1) = Eigen::Vector3f(1, 0, 0);
  T.linear().col(2) = Eigen::Vector3f(0, -1, 0);
  T.translation() = t;
  return T;
}

TsdfVolume fuseViews(const Sdf& sdf, const PinholeCameraf& K, const std::vector<Eigen::Isometry3f>& views) {
  TsdfVolume volume;
  for (const auto& T : views) volume.integrate(renderDepth(sdf, K, T), K, T);
  return volume;
}

}  // namespace

TEST(Tsdf, GeometryOfTheDefaultVolume) {
  const TsdfVolume v;
  EXPECT_NEAR(v.voxelSize(), 0.7f / 512, 1e-7f);
  EXPECT_EQ(v.voxelDims(), Eigen::Vector3i(512, 512, 1024));
  EXPECT_NEAR(v.truncation(), 8 * 0.7f / 512, 1e-6f);
  EXPECT_THROW(TsdfVolume(TsdfParams{Eigen::Vector3f(0.7f, 0.7f, 1.4f), 4}), std::invalid_argument);
  // A box far longer than its shortest side would need a block index of gigabytes (a corrupt
  // file's header, found by fuzz_tsdf_model): refused before allocating.
  EXPECT_THROW(TsdfVolume(TsdfParams{Eigen::Vector3f(10.f, 10.f, 0.001f), 512}), std::invalid_argument);
}

// A fronto-parallel plane: near the optical axis the projective distance is the true one.
TEST(Tsdf, PlaneMatchesTheSignedDistance) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  cv::Mat depth(K.height, K.width, CV_32FC1, cv::Scalar(0.6f));
  const Eigen::Isometry3f T(Eigen::Translation3f(0, 0, 0.6f));  // plane through the model origin
  TsdfVolume volume;
  const std::size_t blocks = volume.integrate(depth, K, T);
  EXPECT_GT(blocks, 100u);
  int checked = 0;
  for (float z = -0.009f; z <= 0.009f; z += 0.0011f)
    for (float x = -0.03f; x <= 0.03f; x += 0.007f) {
      float d;
      ASSERT_TRUE(volume.distanceAt(Eigen::Vector3f(x, 0.01f, z), d));
      // Model z is camera z: in front of the plane (z < 0) is outside, positive.
      EXPECT_NEAR(d, -z, 2e-5f) << "x " << x << " z " << z;
      ++checked;
    }
  EXPECT_GT(checked, 100);
  float d;
  EXPECT_FALSE(volume.distanceAt(Eigen::Vector3f(0, 0, 0.1f), d));  // behind the band: unobserved
  EXPECT_THROW(volume.integrate(cv::Mat(K.height, K.width, CV_16UC1), K, T), std::invalid_argument);
  EXPECT_THROW(volume.integrate(cv::Mat(10, 10, CV_32FC1), K, T), std::invalid_argument);
}

// A sphere from one view: near the view axis the field is the distance to the sphere, and the
// ray cast depth is the analytic depth.
TEST(Tsdf, SphereFieldAndRayCastDepth) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf ball = sphere(Eigen::Vector3f::Zero(), 0.1f);
  const Eigen::Isometry3f T(Eigen::Translation3f(0, 0, 0.6f));
  TsdfVolume volume = fuseViews(ball, K, {T});
  for (float s = -0.006f; s <= 0.006f; s += 0.002f) {
    float d;
    const Eigen::Vector3f p(0.005f, -0.004f, -(0.1f + s));  // just in front of / behind the cap
    ASSERT_TRUE(volume.distanceAt(p, d));
    EXPECT_NEAR(d, ball(p), 3e-4f);
  }
  const ModelView view = volume.rayCast(K, T);
  const cv::Mat truth = renderDepth(ball, K, T);
  int checked = 0;
  double worst = 0;
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const float t = truth.at<float>(v, u);
      const Eigen::Vector3f p = Eigen::Vector3f((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.f) * t;
      // Away from the rim, where the silhouette makes the band one-sided.
      if (!(t > 0) || (p - Eigen::Vector3f(0, 0, 0.6f)).normalized().z() > -0.6f) continue;
      ASSERT_GT(view.depth.at<float>(v, u), 0) << u << "," << v;
      worst = std::max(worst, double(std::abs(view.depth.at<float>(v, u) - t)));
      const cv::Vec3f n = view.normals.at<cv::Vec3f>(v, u);
      const Eigen::Vector3f truth_n = (p - Eigen::Vector3f(0, 0, 0.6f)).normalized();
      EXPECT_GT(truth_n.dot(Eigen::Vector3f(n[0], n[1], n[2])), std::cos(3 * M_PI / 180));
      ++checked;
    }
  EXPECT_GT(checked, 15000);
  EXPECT_LT(worst, 3e-4);  // 0.3 mm at 1.37 mm voxels
  // No surface where nothing was seen.
  EXPECT_EQ(view.depth.at<float>(5, 5), 0.f);
}

TEST(Tsdf, SaveAndLoadKeepEveryVoxel) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Eigen::Isometry3f T(Eigen::Translation3f(0, 0, 0.6f));
  const TsdfVolume volume = fuseViews(sphere(Eigen::Vector3f::Zero(), 0.1f), K, {T});
  const std::string path = ::testing::TempDir() + "/marvis_sphere.tsdf";
  volume.save(path);
  const TsdfVolume loaded = TsdfVolume::load(path);
  EXPECT_EQ(loaded.allocatedBlocks(), volume.allocatedBlocks());
  const cv::Mat a = volume.rayCast(K, T).depth, b = loaded.rayCast(K, T).depth;
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  // Corrupt and truncated files give clear errors.
  { std::ofstream(path, std::ios::binary) << "not a tsdf"; }
  EXPECT_THROW(TsdfVolume::load(path), std::runtime_error);
  EXPECT_THROW(TsdfVolume::load(path + ".missing"), std::runtime_error);
  std::remove(path.c_str());
}

// Models saved before voxels became 16-bit (float distance and weight) still load.
TEST(Tsdf, LoadsTheFloatVoxelFormat) {
  const std::string path = ::testing::TempDir() + "/marvis_float_voxels.tsdf";
  {
    std::ofstream out(path, std::ios::binary);
    const char magic[8] = {'M', 'V', 'T', 'S', 'D', 'F', '0', '1'};
    const float size[3] = {0.7f, 0.7f, 1.4f}, truncation = 8.f, max_weight = 128.f;
    const int resolution = 512, block[3] = {32, 32, 64};  // the block at the model origin
    const uint64_t blocks = 1;
    out.write(magic, 8);
    out.write(reinterpret_cast<const char*>(size), sizeof(size));
    out.write(reinterpret_cast<const char*>(&resolution), sizeof(int));
    out.write(reinterpret_cast<const char*>(&truncation), sizeof(float));
    out.write(reinterpret_cast<const char*>(&max_weight), sizeof(float));
    out.write(reinterpret_cast<const char*>(&blocks), sizeof(blocks));
    out.write(reinterpret_cast<const char*>(block), sizeof(block));
    for (int k = 0; k < kBlockVoxels; ++k) {
      const float voxel[2] = {(float(k % kBlockSide) - 3.5f) / 8.f, 5.f};  // distance grows along x
      out.write(reinterpret_cast<const char*>(voxel), sizeof(voxel));
    }
  }
  const TsdfVolume loaded = TsdfVolume::load(path);
  ASSERT_EQ(loaded.allocatedBlocks(), 1u);
  const TsdfVoxel* v = loaded.voxel(Eigen::Vector3i(256, 256, 512));
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->weight, 5);
  EXPECT_NEAR(v->sdf(), -3.5f / 8.f, 1e-4f);
  // Between voxels 259 and 260 along x (centres at -0.5 and +0.5 / 8 of mu) the distance is 0.
  float d = 1;
  ASSERT_TRUE(loaded.distanceAt(
      loaded.voxelCentre(Eigen::Vector3i(259, 257, 513)) + Eigen::Vector3f(0.5f * loaded.voxelSize(), 0, 0), d));
  EXPECT_NEAR(d, 0.f, 1e-6f);
  std::remove(path.c_str());
}

// Casting only a window, within per-pixel depth ranges that hold the surface, finds exactly
// what the whole cast finds there, and nothing outside the window.
TEST(Tsdf, RayRangesInAWindowKeepTheSurface) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Eigen::Isometry3f T(Eigen::Translation3f(0, 0, 0.6f));
  const TsdfVolume volume = fuseViews(sphere(Eigen::Vector3f::Zero(), 0.1f), K, {T});
  const ModelView full = volume.rayCast(K, T, 0.2f, 1.3f);
  const cv::Rect window(200, 150, 240, 180);
  cv::Mat range(window.size(), CV_32FC2, cv::Scalar(0.45f, 0.65f));  // the sphere's front: 0.5 m
  range(cv::Rect(0, 0, 10, 10)).setTo(cv::Scalar(0, 0));             // skipped pixels
  ModelView view;
  volume.rayCastInto(view, K, T, 0.2f, 1.3f, window, range);
  int hits = 0;
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const float z = view.depth.at<float>(v, u);
      const bool inside = window.contains(cv::Point(u, v)) && !cv::Rect(200, 150, 10, 10).contains(cv::Point(u, v));
      if (!inside) {
        ASSERT_EQ(z, 0.f) << u << "," << v;
        continue;
      }
      ASSERT_NEAR(z, full.depth.at<float>(v, u), 1e-6f) << u << "," << v;
      hits += z > 0;
    }
  EXPECT_GT(hits, 10000);
  // Casting again into the same view reuses its images, and a range of the wrong size is refused.
  const float* before = view.depth.ptr<float>(0);
  volume.rayCastInto(view, K, T, 0.2f, 1.3f, window, range);
  EXPECT_EQ(view.depth.ptr<float>(0), before);
  EXPECT_THROW(volume.rayCastInto(view, K, T, 0.2f, 1.3f, window, cv::Mat(10, 10, CV_32FC2)), std::invalid_argument);
}

// Algorithm 4 on a sphere whose x > 0 half the renderer clips away: the mask is set exactly
// where the ray's first hit on the sphere has x > 0, with the adaptive step and with the
// uniformly fine one, and marched only around the pose's ray-cast surface; nothing when nothing
// is clipped; bad cameras, steps and model depths refused.
TEST(Tsdf, ClippedRegionCastMarksTheClippedHalf) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Eigen::Isometry3f T(Eigen::Translation3f(0, 0, 0.6f));
  const float r = 0.1f;
  const TsdfVolume volume = fuseViews(sphere(Eigen::Vector3f::Zero(), r), K, {T});
  ClippedRegion region;
  region.volume.half = Eigen::Vector3f::Constant(0.15f);
  region.kept.centre = Eigen::Vector3f(-0.075f, 0, 0);
  region.kept.half = Eigen::Vector3f(0.075f, 0.15f, 0.15f);
  ClippedCastParams uniform;
  uniform.adaptive = false;
  const cv::Mat adaptive_mask = volume.castClippedRegion(K, T, region),
                uniform_mask = volume.castClippedRegion(K, T, region, uniform);
  // Marched only around the surface that the pose's ray cast found (it has no depth where
  // it found no normal, at the rim).
  const cv::Mat seeded = volume.castClippedRegion(K, T, region, {}, volume.rayCast(K, T).depth);
  ASSERT_EQ(adaptive_mask.type(), CV_8UC1);
  ASSERT_EQ(adaptive_mask.size(), cv::Size(K.width, K.height));
  for (const cv::Mat* mask : {&adaptive_mask, &uniform_mask, &seeded}) {
    int set = 0, wrong = 0;
    for (int v = 0; v < K.height; ++v)
      for (int u = 0; u < K.width; ++u) {
        // The analytic first hit of the pixel's ray on the sphere (camera at -0.6 m on z).
        const Eigen::Vector3f d = Eigen::Vector3f((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.f).normalized();
        const Eigen::Vector3f o(0, 0, -0.6f);
        const float b = o.dot(d), disc = b * b - (o.squaredNorm() - r * r);
        const bool hit = disc > 0;
        const Eigen::Vector3f p = o + d * (-b - std::sqrt(std::max(disc, 0.f)));
        const bool expected = hit && p.x() > 0;
        const bool is_set = mask->at<uchar>(v, u) == 255;
        set += is_set;
        // Near the clipping plane, and at the rim (where one view leaves the band one-sided),
        // either answer is right.
        const float miss_distance = std::sqrt(std::max(0.f, o.squaredNorm() - b * b));
        const bool grazing = hit && (p / r).dot(d) > -0.3f;
        const bool ambiguous = std::abs(p.x()) < 0.002f || std::abs(miss_distance - r) < 0.003f || grazing;
        if (is_set != expected && !ambiguous) ++wrong;
      }
    EXPECT_GT(set, 5000);
    EXPECT_EQ(wrong, 0);
  }
  EXPECT_LT(cv::countNonZero(adaptive_mask != uniform_mask), 40);  // both find the same crossings
  EXPECT_THROW(volume.castClippedRegion(K, T, region, {}, cv::Mat(10, 10, CV_32FC1)), std::invalid_argument);
  // Nothing clipped: the kept box holds the volume's.
  region.kept = region.volume;
  EXPECT_EQ(cv::countNonZero(volume.castClippedRegion(K, T, region)), 0);
  PinholeCameraf bad = K;
  bad.fx = 0;
  EXPECT_THROW(volume.castClippedRegion(bad, T, region), std::invalid_argument);
  ClippedCastParams bad_step;
  bad_step.near_step_factor = 0;
  EXPECT_THROW(volume.castClippedRegion(K, T, region, bad_step), std::invalid_argument);
}

// Every case of the derived marching-cubes table is closed: each edge used by a case's
// triangles is shared by exactly two of them (inside the cube) or lies on the cube's faces
// where the neighbour continues it; here: every cut edge is used, no uncut edge is.
TEST(MarchingCubes, TableUsesExactlyTheCutEdges) {
  for (int inside = 0; inside < 256; ++inside) {
    std::array<int, 12> uses{};
    for (const Eigen::Vector3i& t : cubeCaseTriangles(inside))
      for (int i = 0; i < 3; ++i) ++uses[std::size_t(t[i])];
    for (int e = 0; e < 12; ++e) {
      const Eigen::Vector2i ab = cubeEdgeCorners(e);
      const bool cut = ((inside >> ab.x()) & 1) != ((inside >> ab.y()) & 1);
      EXPECT_EQ(cut, uses[std::size_t(e)] > 0) << "case " << inside << " edge " << e;
    }
  }
  EXPECT_TRUE(cubeCaseTriangles(0).empty());
  EXPECT_TRUE(cubeCaseTriangles(255).empty());
  EXPECT_EQ(cubeCaseTriangles(1).size(), 1u);
}

TEST(MarchingCubes, SphereMeshLiesOnTheSphereAndFacesOut) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf ball = sphere(Eigen::Vector3f::Zero(), 0.1f);
  std::vector<Eigen::Isometry3f> views;
  for (float yaw : {-60.f, -30.f, 0.f, 30.f, 60.f})
    views.push_back(Eigen::Isometry3f(Eigen::Translation3f(0, 0, 0.6f)) * pose(0, yaw, 0, Eigen::Vector3f::Zero()));
  const TsdfVolume volume = fuseViews(ball, K, views);
  const TriangleMesh mesh = extractMesh(volume);
  ASSERT_GT(mesh.triangles.size(), 10000u);
  double worst = 0, sum2 = 0;
  for (const auto& p : mesh.vertices) {
    worst = std::max(worst, double(std::abs(ball(p))));
    sum2 += double(ball(p)) * ball(p);
  }
  EXPECT_LT(std::sqrt(sum2 / mesh.vertices.size()), 2e-4);  // 0.2 mm RMS at 1.37 mm voxels
  EXPECT_LT(worst, 2e-3);
  int outward = 0;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3f a = mesh.vertices[t[0]], b = mesh.vertices[t[1]], c = mesh.vertices[t[2]];
    outward += (b - a).cross(c - a).dot(a + b + c) > 0;
  }
  EXPECT_GT(outward, 0.99 * mesh.triangles.size());
  const std::string path = ::testing::TempDir() + "/marvis_sphere.ply";
  writePly(mesh, path);
  const TriangleMesh back = readPly(path);
  EXPECT_EQ(back.vertices.size(), mesh.vertices.size());
  EXPECT_EQ(back.triangles.size(), mesh.triangles.size());
  std::remove(path.c_str());
}

// ICP recovers a known 6-DoF motion of the head-like body from the model's ray-cast view.
// The frozen model splatted from its mesh vertices sees what the ray cast sees: nearly the
// same pixels, points on the sphere, and normals no worse than the ray cast's (against the
// true ones), from a view between the fused ones.
TEST(SurfaceSplatting, AgreesWithTheRayCast) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf ball = sphere(Eigen::Vector3f::Zero(), 0.1f);
  std::vector<Eigen::Isometry3f> views;
  for (float yaw : {-60.f, -30.f, 0.f, 30.f, 60.f})
    views.push_back(Eigen::Isometry3f(Eigen::Translation3f(0, 0, 0.6f)) * pose(0, yaw, 0, Eigen::Vector3f::Zero()));
  const TsdfVolume volume = fuseViews(ball, K, views);
  const TriangleMesh mesh = extractMesh(volume);
  const Eigen::Isometry3f T =
      Eigen::Isometry3f(Eigen::Translation3f(0.01f, -0.02f, 0.62f)) * pose(5, 17, 0, Eigen::Vector3f::Zero());
  const ModelView cast = volume.rayCast(K, T, 0.2f, 1.3f);
  const ModelView splat = splatSurface(mesh.vertices, mesh.normals, K, T, 0.2f, 1.3f);
  const Eigen::Vector3f centre = T.translation();  // the sphere's, camera frame
  int both = 0, cast_only = 0, splat_only = 0;
  double cast_d2 = 0, splat_d2 = 0;
  std::vector<float> cast_deg, splat_deg;
  auto angleDeg = [](const cv::Vec3f& n, const Eigen::Vector3f& truth) {
    return std::acos(std::clamp(Eigen::Vector3f(n[0], n[1], n[2]).dot(truth), -1.f, 1.f)) * 180 / float(M_PI);
  };
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const bool c = cast.depth.at<float>(v, u) > 0, sp = splat.depth.at<float>(v, u) > 0;
      cast_only += c && !sp;
      splat_only += sp && !c;
      if (!(c && sp)) continue;
      ++both;
      const cv::Vec3f a = cast.vertices.at<cv::Vec3f>(v, u), b = splat.vertices.at<cv::Vec3f>(v, u);
      const Eigen::Vector3f pa(a[0], a[1], a[2]), pb(b[0], b[1], b[2]);
      cast_d2 += std::pow((pa - centre).norm() - 0.1f, 2);
      splat_d2 += std::pow((pb - centre).norm() - 0.1f, 2);
      cast_deg.push_back(angleDeg(cast.normals.at<cv::Vec3f>(v, u), (pa - centre).normalized()));
      splat_deg.push_back(angleDeg(splat.normals.at<cv::Vec3f>(v, u), (pb - centre).normalized()));
    }
  ASSERT_GT(both, 20000);
  EXPECT_LT(cast_only, 0.01 * both);            // no holes
  EXPECT_LT(splat_only, 0.03 * both);           // a pixel's rim at the silhouette
  EXPECT_LT(std::sqrt(splat_d2 / both), 5e-4);  // on the sphere (the ray cast's for reference)
  EXPECT_LT(std::sqrt(splat_d2 / both), 1.5 * std::sqrt(cast_d2 / both) + 1e-4);
  auto median = [](std::vector<float> x) {
    std::nth_element(x.begin(), x.begin() + x.size() / 2, x.end());
    return x[x.size() / 2];
  };
  EXPECT_LT(median(splat_deg), median(cast_deg) + 0.5f) << "ray cast " << median(cast_deg) << " deg";
}

// Whether two model views hold the same bits (NaN where the other has NaN).
bool sameView(const ModelView& a, const ModelView& b) {
  cv::Mat diff;
  cv::compare(a.depth, b.depth, diff, cv::CMP_NE);
  if (cv::countNonZero(diff)) return false;
  for (const auto& [x, y] : {std::pair<const cv::Mat&, const cv::Mat&>(a.vertices, b.vertices),
                             std::pair<const cv::Mat&, const cv::Mat&>(a.normals, b.normals)}) {
    for (int v = 0; v < x.rows; ++v)
      for (int u = 0; u < x.cols; ++u)
        for (int c = 0; c < 3; ++c) {
          const float p = x.at<cv::Vec3f>(v, u)[c], q = y.at<cv::Vec3f>(v, u)[c];
          if (!(p == q || (std::isnan(p) && std::isnan(q)))) return false;
        }
  }
  return true;
}

// A view reused from frame to frame (the tracker's) is cleared where the last producer wrote,
// the last splat or a ray cast: it equals a fresh splat, whatever windows came before.
TEST(SurfaceSplatting, AReusedViewEqualsAFreshOne) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const TsdfVolume volume = fuseViews(sphere(Eigen::Vector3f::Zero(), 0.1f), K,
                                      {Eigen::Isometry3f(Eigen::Translation3f(0, 0, 0.6f))});
  const TriangleMesh mesh = extractMesh(volume);
  const Eigen::Isometry3f here(Eigen::Translation3f(0.03f, 0.f, 0.6f)), there(Eigen::Translation3f(-0.04f, 0.02f, 0.62f));
  ModelView reused;
  volume.rayCastInto(reused, K, there, 0.2f, 1.3f, cv::Rect(), cv::Mat());  // the whole image written
  const cv::Rect windows[] = {cv::Rect(100, 80, 300, 300), cv::Rect(250, 150, 200, 150), cv::Rect()};
  for (const cv::Rect& w : windows) {
    splatSurface(mesh.vertices, mesh.normals, K, here, 0.2f, 1.3f, w, reused);
    EXPECT_TRUE(sameView(reused, splatSurface(mesh.vertices, mesh.normals, K, here, 0.2f, 1.3f, w)))
        << "window " << w.x << "," << w.y << " " << w.width << "x" << w.height;
    splatSurface(mesh.vertices, mesh.normals, K, there, 0.2f, 1.3f, cv::Rect(0, 0, 640, 240), reused);
  }
}

// The ray cast clears only what the last producer wrote and what it casts: into a reused view,
// after a whole-image cast, a splat, other windows and a cast that misses the model, it gives
// what a fresh view gets.
TEST(Tsdf, ARayCastIntoAReusedViewEqualsAFreshOne) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const TsdfVolume volume = fuseViews(sphere(Eigen::Vector3f::Zero(), 0.1f), K,
                                      {Eigen::Isometry3f(Eigen::Translation3f(0, 0, 0.6f))});
  const TriangleMesh mesh = extractMesh(volume);
  const Eigen::Isometry3f here(Eigen::Translation3f(0.03f, 0.f, 0.6f)), there(Eigen::Translation3f(-0.04f, 0.02f, 0.62f));
  const Eigen::Isometry3f away(Eigen::Translation3f(2.f, 0.f, 0.6f));  // the model outside the image
  auto fresh = [&](const Eigen::Isometry3f& T, const cv::Rect& w) {
    ModelView v;
    volume.rayCastInto(v, K, T, 0.2f, 1.3f, w, cv::Mat());
    return v;
  };
  ModelView reused;
  volume.rayCastInto(reused, K, there, 0.2f, 1.3f, cv::Rect(), cv::Mat());
  const cv::Rect windows[] = {cv::Rect(100, 80, 300, 300), cv::Rect(250, 150, 200, 150), cv::Rect(0, 0, 640, 240),
                              cv::Rect()};
  for (const cv::Rect& w : windows) {
    volume.rayCastInto(reused, K, here, 0.2f, 1.3f, w, cv::Mat());
    EXPECT_TRUE(sameView(reused, fresh(here, w))) << "window " << w.x << "," << w.y << " " << w.width << "x" << w.height;
    volume.rayCastInto(reused, K, away, 0.2f, 1.3f, w, cv::Mat());
    EXPECT_TRUE(sameView(reused, fresh(away, w)));
    EXPECT_EQ(cv::countNonZero(reused.depth), 0);
    splatSurface(mesh.vertices, mesh.normals, K, there, 0.2f, 1.3f, cv::Rect(0, 200, 640, 280), reused);
    volume.rayCastInto(reused, K, there, 0.2f, 1.3f, cv::Rect(300, 0, 340, 480), cv::Mat());
  }
}

// The normal is the central difference of the interpolated field one voxel either side along
// each axis: where all six samples are observed it is their normalised difference, elsewhere
// there is none. Checked on a cap seen once (its rim and the unseen back are unobserved), at
// points that straddle blocks.
TEST(Tsdf, NormalIsTheCentralDifferenceOfTheField) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const TsdfVolume volume = fuseViews(sphere(Eigen::Vector3f::Zero(), 0.1f), K,
                                      {Eigen::Isometry3f(Eigen::Translation3f(0, 0, 0.6f))});
  const float h = volume.voxelSize();
  int with_normal = 0, without = 0;
  unsigned seed = 7;
  auto uniform = [&seed]() {
    seed = seed * 1664525u + 1013904223u;
    return float(seed >> 8) / float(1u << 24);
  };
  for (int n = 0; n < 20000; ++n) {
    // Near the sphere, in front (observed) and around the rim and behind it (partly or not).
    const Eigen::Vector3f dir = Eigen::Vector3f(uniform() - 0.5f, uniform() - 0.5f, -uniform()).normalized();
    const Eigen::Vector3f p = dir * (0.1f + (uniform() - 0.5f) * 0.02f);
    float grad[3];
    bool all_observed = true;
    for (int a = 0; a < 3; ++a) {
      Eigen::Vector3f d = Eigen::Vector3f::Zero();
      d[a] = h;
      float s1, s2;
      all_observed = volume.distanceAt(p + d, s1) && volume.distanceAt(p - d, s2) && all_observed;
      grad[a] = s1 - s2;
    }
    Eigen::Vector3f normal;
    const bool got = volume.normalAt(p, normal);
    if (!all_observed) {
      ASSERT_FALSE(got) << p.transpose();
      ++without;
      continue;
    }
    const Eigen::Vector3f difference(grad[0], grad[1], grad[2]);
    if (difference.norm() < 1e-5f) continue;  // beyond the truncation the field is flat: no normal
    ASSERT_TRUE(got) << p.transpose();
    ++with_normal;
    const Eigen::Vector3f expected = difference.normalized();
    ASSERT_GT(expected.dot(normal), 1.f - 1e-5f) << p.transpose();
  }
  EXPECT_GT(with_normal, 5000);
  EXPECT_GT(without, 1000);
}

// The depth test runs in bands of rows, one per thread: whatever the number of threads, each
// pixel goes to the same point (the nearest, the first of equals), as in one loop.
TEST(SurfaceSplatting, TheSameOnAnyNumberOfThreads) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Eigen::Isometry3f T0 = facing();
  const TsdfVolume volume =
      fuseViews(headLike(), K, {T0, T0 * pose(0, 0, 25, Eigen::Vector3f::Zero()), T0 * pose(0, 0, -25, Eigen::Vector3f::Zero())});
  const TriangleMesh mesh = extractMesh(volume);
  const Eigen::Isometry3f T = T0 * pose(3, 10, 0, Eigen::Vector3f(0.01f, 0.f, 0.f));
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const ModelView one = splatSurface(mesh.vertices, mesh.normals, K, T, 0.2f, 1.3f, cv::Rect(120, 60, 400, 360));
  ASSERT_GT(cv::countNonZero(one.depth), 10000);
  for (int n : {2, 3, 7}) {
    omp_set_num_threads(n);
    EXPECT_TRUE(sameView(one, splatSurface(mesh.vertices, mesh.normals, K, T, 0.2f, 1.3f, cv::Rect(120, 60, 400, 360))))
        << n << " threads";
  }
  omp_set_num_threads(threads);
}

// The live points of a frame are its pixels with a vertex and a normal, row by row: collected
// within the depth's box (makeLiveFrame) they are those of the whole map, and ICP given maps
// alone (points collected there) finds the same pose bit for bit.
TEST(Icp, LivePointsAreThePixelsWithAVertexAndANormal) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  const Eigen::Isometry3f T0 = facing();
  const LiveFrame live = makeLiveFrame(renderDepth(head, K, T0 * pose(0, 10, 0, Eigen::Vector3f::Zero())), K);
  ASSERT_EQ(live.points.size(), live.vertices.size());
  for (std::size_t l = 0; l < live.vertices.size(); ++l) {
    const cv::Mat &vm = live.vertices[l], &nm = live.normals[l];
    LivePoints whole;
    collectLivePoints(vm, nm, cv::Rect(0, 0, vm.cols, vm.rows), whole);
    ASSERT_EQ(whole.vertices.size(), live.points[l].vertices.size()) << "level " << l;
    EXPECT_EQ(whole.row_start, live.points[l].row_start);
    std::size_t k = 0;
    for (int v = 0; v < vm.rows; ++v)
      for (int u = 0; u < vm.cols; ++u)
        if (!std::isnan(nm.at<cv::Vec3f>(v, u)[2])) {
          ASSERT_LT(k, whole.vertices.size());
          EXPECT_EQ(whole.vertices[k], vm.at<cv::Vec3f>(v, u));
          EXPECT_EQ(whole.normals[k++], nm.at<cv::Vec3f>(v, u));
        }
    EXPECT_EQ(k, whole.vertices.size());
  }
  EXPECT_GT(live.points[0].vertices.size(), 5000u);
  const TsdfVolume volume = fuseViews(head, K, {T0});
  const ModelView ref = volume.rayCast(K, T0);
  LiveFrame maps_only;
  maps_only.vertices = live.vertices;
  maps_only.normals = live.normals;
  const IcpResult a = alignToModel(live, ref, K, T0, T0), b = alignToModel(maps_only, ref, K, T0, T0);
  ASSERT_TRUE(a.ok) << a.failure;
  EXPECT_TRUE(a.camera_from_model.matrix() == b.camera_from_model.matrix());
  EXPECT_EQ(a.inliers, b.inliers);
}

TEST(Icp, RecoversAKnownMotion) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  const Sdf head = headLike();
  const Eigen::Isometry3f T0 = facing();
  const TsdfVolume volume = fuseViews(
      head, K, {T0, T0 * pose(0, 0, 20, Eigen::Vector3f::Zero()), T0 * pose(0, 0, -20, Eigen::Vector3f::Zero())});
  const ModelView ref = volume.rayCast(K, T0);
  const Eigen::Isometry3f motion = pose(2.f, -3.f, 1.5f, Eigen::Vector3f(0.008f, -0.005f, 0.006f));
  const Eigen::Isometry3f T1 = motion * T0;
  const LiveFrame live = makeLiveFrame(renderDepth(head, K, T1), K);
  const IcpResult r = alignToModel(live, ref, K, T0, T0);
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_LT((r.camera_from_model.translation() - T1.translation()).norm(), 5e-4f);
  EXPECT_LT(rotationErrorDeg(r.camera_from_model, T1), 0.1f);
  EXPECT_LT(r.rms, 5e-4f);
}

TEST(Icp, DetectsDegenerateAndNonOverlappingScenes) {
  const PinholeCameraf K{640, 480, 525, 525, 320, 240};
  // A plane determines only three of the six degrees of freedom.
  cv::Mat plane(K.height, K.width, CV_32FC1, cv::Scalar(0.6f));
  const Eigen::Isometry3f T(Eigen::Translation3f(0, 0, 0.6f));
  TsdfVolume volume;
  volume.integrate(plane, K, T);
  const ModelView ref = volume.rayCast(K, T);
  const IcpResult flat = alignToModel(makeLiveFrame(plane, K), ref, K, T, T);
  EXPECT_FALSE(flat.ok);
  EXPECT_NE(flat.failure.find("degenerate"), std::string::npos) << flat.failure;

  // The head moved 5 cm: projective association finds no pairs within 10 mm.
  const Sdf head = headLike();
  const TsdfVolume model = fuseViews(head, K, {facing()});
  const LiveFrame moved = makeLiveFrame(renderDepth(head, K, facing(Eigen::Vector3f(0.05f, 0, 0.6f))), K);
  const IcpResult far = alignToModel(moved, model.rayCast(K, facing()), K, facing(), facing());
  EXPECT_FALSE(far.ok);
  // Nothing to align.
  const IcpResult none = alignToModel(makeLiveFrame(cv::Mat(K.height, K.width, CV_32FC1, cv::Scalar(0)), K),
                                      model.rayCast(K, facing()), K, facing(), facing());
  EXPECT_FALSE(none.ok);
}
