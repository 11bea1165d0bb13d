// Registration of a volume's skin to a reference model: the skin extraction against an
// analytic head (no cavity walls, points on the surface, outward normals), coarse and fine
// registration recovering known rigid and scaled placements of a synthetic head and of the
// real CT head's skin, from perturbed starts, and clear errors for bad input.
#include "marvis_render/registration.hpp"
#include "marvis_render/registration_file.hpp"
#include "marvis_render/skin_surface.hpp"
#include "marvis_render/volume_io.hpp"

#include <gtest/gtest.h>

#include <sys/stat.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>

using namespace marvis_render;

namespace {

constexpr double kDeg = M_PI / 180.0;

// Approximate signed distance (mm) of a head: an ellipsoid skull with a nose on the anterior
// (-y) side, and an air cavity inside it (which the skin must not include).
double headDistance(const Eigen::Vector3d& p) {
  auto ellipsoid = [](const Eigen::Vector3d& q, const Eigen::Vector3d& c, const Eigen::Vector3d& a) {
    return ((q - c).cwiseQuotient(a).norm() - 1) * a.minCoeff();
  };
  const double skull = ellipsoid(p, {0, 0, 0}, {75, 95, 110});
  const double nose = ellipsoid(p, {0, -92, -10}, {14, 22, 28});
  const double cavity = -ellipsoid(p, {0, 0, 10}, {30, 30, 30});
  return std::max(std::min(skull, nose), cavity);
}

Volume syntheticHead(double spacing_mm = 2.0) {
  Volume v;
  v.size = Eigen::Vector3i(90, 110, 126);
  v.spacing = Eigen::Vector3d::Constant(spacing_mm);
  v.origin = -0.5 * spacing_mm * (v.size.cast<double>() - Eigen::Vector3d::Ones());
  v.data.resize(v.voxelCount());
  for (int k = 0; k < v.size.z(); ++k)
    for (int j = 0; j < v.size.y(); ++j)
      for (int i = 0; i < v.size.x(); ++i) {
        const Eigen::Vector3d p = v.origin + spacing_mm * Eigen::Vector3d(i, j, k);
        v.at(i, j, k) = float(1000.0 / (1.0 + std::exp(headDistance(p) / 1.5)));  // tissue 1000, air 0
      }
  return v;
}

// The part of the skin a camera in front of the face sees, in a head frame placed by
// head_from_volume, with noise along the normals and an even subset.
OrientedPoints frontModel(const OrientedPoints& skin, const Eigen::Affine3d& head_from_volume, double noise_m,
                          const Eigen::Vector3d& anterior, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, noise_m);
  OrientedPoints model;
  const Eigen::Matrix3d normal_map = head_from_volume.linear().inverse().transpose();
  for (std::size_t i = 0; i < skin.size(); i += 2) {
    if (skin.normals[i].cast<double>().dot(anterior) < -0.2) continue;
    const Eigen::Vector3d n = skin.normals[i].cast<double>();
    const Eigen::Vector3d p = skin.points[i].cast<double>() + noise(rng) * n;
    model.points.push_back((head_from_volume * p).cast<float>());
    model.normals.push_back((normal_map * n).normalized().cast<float>());
  }
  return model;
}

// RMS distance (mm) between skin points placed by two placements.
double placementErrorMm(const OrientedPoints& skin, const Eigen::Affine3d& a, const Eigen::Affine3d& b) {
  double sum = 0;
  int n = 0;
  for (std::size_t i = 0; i < skin.size(); i += 5, ++n) {
    const Eigen::Vector3d p = skin.points[i].cast<double>();
    sum += (a * p - b * p).squaredNorm();
  }
  return 1e3 * std::sqrt(sum / n);
}

Eigen::Affine3d truePlacement(const VolumeAnatomy& anatomy, double yaw_deg, double pitch_deg, const Eigen::Vector3d& t,
                              const Eigen::Vector3d& scale = Eigen::Vector3d::Ones()) {
  Eigen::Affine3d m = Eigen::Affine3d::Identity();
  m.linear() = (Eigen::AngleAxisd(yaw_deg * kDeg, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(pitch_deg * kDeg, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix() *
               presetRotation(anatomy) * scale.asDiagonal();
  m.translation() = t;
  return m;
}

class SyntheticHead : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    volume_ = new Volume(syntheticHead());
    SkinSurfaceParams p;
    p.iso_value = 500;
    skin_ = new OrientedPoints(extractSkinSurface(*volume_, p));
  }
  static void TearDownTestSuite() {
    delete volume_;
    delete skin_;
  }
  static Volume* volume_;
  static OrientedPoints* skin_;
};
Volume* SyntheticHead::volume_ = nullptr;
OrientedPoints* SyntheticHead::skin_ = nullptr;

TEST_F(SyntheticHead, SkinLiesOnTheOuterSurfaceWithOutwardNormals) {
  ASSERT_GT(skin_->size(), 5000u);
  int outward = 0;
  for (std::size_t i = 0; i < skin_->size(); ++i) {
    const Eigen::Vector3d p = skin_->points[i].cast<double>() * 1e3;
    ASSERT_LT(std::abs(headDistance(p)), 0.6) << "point off the surface at " << p.transpose();
    ASSERT_GT((p - Eigen::Vector3d(0, 0, 10)).norm(), 40.0) << "a point of the inner cavity's wall";
    // The outward normal points along the distance's gradient.
    const Eigen::Vector3d n = skin_->normals[i].cast<double>();
    outward += headDistance(p + 2 * n) > headDistance(p - 2 * n);
  }
  EXPECT_GT(outward, int(0.99 * double(skin_->size())));
}

TEST_F(SyntheticHead, SkinHasNoCapWhereTheHeadLeavesTheGrid) {
  // Cut the head at the top: tissue now touches the grid's last slices; no point is made there.
  Volume cut = *volume_;
  cut.size.z() = 100;
  cut.data.resize(cut.voxelCount());
  SkinSurfaceParams p;
  p.iso_value = 500;
  const OrientedPoints s = extractSkinSurface(cut, p);
  ASSERT_GT(s.size(), 3000u);
  const double top = (cut.origin.z() + 2.0 * (cut.size.z() - 1)) * 1e-3;
  for (const auto& n : s.normals) ASSERT_LT(n.z(), 0.999f);  // nothing flat facing up ...
  for (const auto& x : s.points) ASSERT_LE(x.z(), top + 1e-6);
}

TEST_F(SyntheticHead, RigidPlacementIsRecoveredFromCoarse) {
  VolumeAnatomy anatomy;  // anterior -y, superior +z
  const Eigen::Affine3d truth = truePlacement(anatomy, 8, -5, {0.012, -0.02, 0.015});
  const OrientedPoints model = frontModel(*skin_, truth, 0.0007, anatomy.anterior, 1);
  CoarseParams cp;
  cp.anatomy = anatomy;
  const Placement coarse = coarseRegistration(model, *skin_, cp);
  const double coarse_mm = placementErrorMm(*skin_, coarse.matrix(), truth);
  EXPECT_LT(coarse_mm, 25.0);
  SkinRegistration reg(*skin_);
  const RegistrationResult r = reg.refine(model, coarse, FineParams());
  EXPECT_TRUE(r.converged) << r.message;
  const double fine_mm = placementErrorMm(*skin_, r.placement.matrix(), truth);
  std::printf("synthetic rigid: coarse %.2f mm, fine %.3f mm; %s\n", coarse_mm, fine_mm, r.message.c_str());
  EXPECT_LT(fine_mm, 0.5);
  EXPECT_NEAR(r.placement.scale.norm(), std::sqrt(3.0), 1e-9);  // rigid: no scale
  EXPECT_GT(r.inlier_ratio, 0.9);
}

TEST_F(SyntheticHead, CoarsePlacementFindsTheFaceWhenTheModelFacedTheCamera) {
  // The model frame faced the camera upright (R_roi = I): the profiles give the translation.
  VolumeAnatomy anatomy;
  const Eigen::Affine3d truth = truePlacement(anatomy, 0, 0, {0.035, -0.02, 0.06});
  const OrientedPoints model = frontModel(*skin_, truth, 0.0007, anatomy.anterior, 6);
  CoarseParams cp;
  cp.anatomy = anatomy;
  const double mm = placementErrorMm(*skin_, coarseRegistration(model, *skin_, cp).matrix(), truth);
  std::printf("synthetic coarse, facing the camera: %.2f mm\n", mm);
  EXPECT_LT(mm, 3.0);
}

TEST_F(SyntheticHead, ConvergesFromStartsThirtyDegreesAndThirtyMillimetresOff) {
  VolumeAnatomy anatomy;
  const Eigen::Affine3d truth = truePlacement(anatomy, 0, 0, {0.0, 0.0, 0.0});
  const OrientedPoints model = frontModel(*skin_, truth, 0.0007, anatomy.anterior, 2);
  SkinRegistration reg(*skin_);
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0, 1);
  int ok = 0;
  const int trials = 6;
  for (int t = 0; t < trials; ++t) {
    Eigen::Vector3d axis(g(rng), g(rng), g(rng)), dir(g(rng), g(rng), g(rng));
    Placement start = Placement::fromMatrix(truth.matrix());
    // Perturb about the model's centre: turn the volume 30 deg, move it 30 mm.
    start.rotation = Eigen::AngleAxisd(30 * kDeg, axis.normalized()).toRotationMatrix() * start.rotation;
    start.translation += 0.03 * dir.normalized();
    const RegistrationResult r = reg.refine(model, start, FineParams());
    const double e = placementErrorMm(*skin_, r.placement.matrix(), truth);
    ok += r.converged && e < 1.0;
  }
  EXPECT_GE(ok, trials - 1);
}

TEST_F(SyntheticHead, ScaledPlacementIsRecoveredForAGenericVolume) {
  VolumeAnatomy anatomy;
  const Eigen::Vector3d scale(1.07, 0.95, 1.04);  // along the volume's x, y, z
  const Eigen::Affine3d truth = truePlacement(anatomy, 5, 3, {0.0, 0.01, -0.01}, scale);
  const OrientedPoints model = frontModel(*skin_, truth, 0.0005, anatomy.anterior, 3);
  CoarseParams cp;
  cp.anatomy = anatomy;
  cp.estimate_scale = true;
  const Placement coarse = coarseRegistration(model, *skin_, cp);
  FineParams fp;
  fp.estimate_scale = true;
  SkinRegistration reg(*skin_);
  const RegistrationResult r = reg.refine(model, coarse, fp);
  EXPECT_TRUE(r.converged) << r.message;
  std::printf("synthetic scaled: coarse scale %.3f %.3f %.3f, fine %.4f %.4f %.4f\n", coarse.scale.x(),
              coarse.scale.y(), coarse.scale.z(), r.placement.scale.x(), r.placement.scale.y(), r.placement.scale.z());
  // Left-right and top-bottom are well determined by a face; front-back (the volume's y) less so.
  EXPECT_NEAR(r.placement.scale.x(), scale.x(), 0.015);
  EXPECT_NEAR(r.placement.scale.z(), scale.z(), 0.015);
  EXPECT_NEAR(r.placement.scale.y(), scale.y(), 0.08);
  // Where the model is (the face and the sides the camera saw), the volume lands on it.
  OrientedPoints front;
  for (std::size_t i = 0; i < skin_->size(); ++i)
    if (skin_->normals[i].cast<double>().dot(anatomy.anterior) > 0.3) {
      front.points.push_back(skin_->points[i]);
      front.normals.push_back(skin_->normals[i]);
    }
  EXPECT_LT(placementErrorMm(front, r.placement.matrix(), truth), 2.0);
}

TEST(RealVolume, CtHeadSkinIsRegisteredToANoisyPartialModel) {
  Volume v = readVolume(std::string(MARVIS_SHARED_DATA) + "/volumes/headsq_64x64x93_u16le.mhd");
  SkinSurfaceParams p;
  p.iso_value = 500;  // headsq stores HU + 1000: the skin at -500 HU
  const OrientedPoints skin = extractSkinSurface(v, p);
  ASSERT_GT(skin.size(), 5000u);
  VolumeAnatomy anatomy;
  anatomy.superior = Eigen::Vector3d(0, 0, -1);  // headsq: the crown toward low z
  const Eigen::Affine3d truth = truePlacement(anatomy, -6, 4, {0.02, 0.005, -0.03});
  OrientedPoints model = frontModel(skin, truth, 0.001, anatomy.anterior, 4);
  CoarseParams cp;
  cp.anatomy = anatomy;
  const Placement coarse = coarseRegistration(model, skin, cp);
  SkinRegistration reg(skin);
  const RegistrationResult r = reg.refine(model, coarse, FineParams());
  const double coarse_mm = placementErrorMm(skin, coarse.matrix(), truth);
  const double fine_mm = placementErrorMm(skin, r.placement.matrix(), truth);
  std::printf("headsq: %zu skin points, coarse %.2f mm, fine %.3f mm; %s\n", skin.size(), coarse_mm, fine_mm,
              r.message.c_str());
  EXPECT_TRUE(r.converged) << r.message;
  EXPECT_LT(coarse_mm, 20.0);
  EXPECT_LT(fine_mm, 0.6);
}

TEST(BadInput, EmptyModelOrSkinIsRefusedWithAReason) {
  OrientedPoints empty;
  Volume v = syntheticHead(4.0);
  v.size = Eigen::Vector3i(45, 55, 63);
  v.data.assign(v.voxelCount(), 0.f);  // all air: no skin at any iso-value
  SkinSurfaceParams p;
  p.iso_value = 500;
  const OrientedPoints none = extractSkinSurface(v, p);
  EXPECT_TRUE(none.empty());
  try {
    SkinRegistration reg(none);
    FAIL() << "a volume without a skin was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("iso-value"), std::string::npos) << e.what();
  }
  EXPECT_THROW(coarseRegistration(empty, none, CoarseParams()), std::invalid_argument);
  OrientedPoints skin;
  for (int i = 0; i < 200; ++i) {
    skin.points.emplace_back(0.001f * i, 0, 0);
    skin.normals.emplace_back(0, -1, 0);
  }
  SkinRegistration reg(skin);
  try {
    reg.refine(empty, Placement(), FineParams());
    FAIL() << "an empty model was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("reference model"), std::string::npos) << e.what();
  }
  OrientedPoints nan_model = skin;
  nan_model.points[7].x() = std::nanf("");
  EXPECT_THROW(reg.refine(nan_model, Placement(), FineParams()), std::invalid_argument);
}

TEST(BadInput, NonRigidUserTransformsAreRefused) {
  Eigen::Matrix4d shear = Eigen::Matrix4d::Identity();
  shear(0, 1) = 0.2;
  EXPECT_THROW(Placement::fromMatrix(shear), std::invalid_argument);
  Eigen::Matrix4d mirror = Eigen::Matrix4d::Identity();
  mirror(2, 2) = -1;
  EXPECT_THROW(Placement::fromMatrix(mirror), std::invalid_argument);
  Eigen::Matrix4d nan = Eigen::Matrix4d::Identity();
  nan(1, 3) = std::nan("");
  EXPECT_THROW(Placement::fromMatrix(nan), std::invalid_argument);
  // A rotation times a scale per axis is accepted and decomposed.
  Eigen::Affine3d m = Eigen::Affine3d::Identity();
  m.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix() *
               Eigen::Vector3d(1.1, 0.9, 1.0).asDiagonal();
  m.translation() = Eigen::Vector3d(0.1, -0.2, 0.3);
  const Placement p = Placement::fromMatrix(m.matrix());
  EXPECT_TRUE(p.matrix().matrix().isApprox(m.matrix(), 1e-9));
  EXPECT_NEAR(p.scale.x(), 1.1, 1e-9);
}

TEST(BadInput, AnatomyAxesMustBeOrthogonal) {
  VolumeAnatomy a;
  a.superior = Eigen::Vector3d(0, -1, 0);  // the same as anterior
  EXPECT_THROW(presetRotation(a), std::invalid_argument);
  VolumeAnatomy ok;
  const Eigen::Matrix3d R = presetRotation(ok);
  EXPECT_TRUE((R * ok.anterior).isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_TRUE((R * ok.superior).isApprox(Eigen::Vector3d::UnitZ()));
  EXPECT_TRUE((R * Eigen::Vector3d(1, 0, 0)).isApprox(Eigen::Vector3d::UnitY()));  // LPS +x is the patient's left
}

TEST(RegistrationFile, RoundTripsAndKeepsThePreviousFileWhenWritingFails) {
  const std::string path = ::testing::TempDir() + "marvis_test.registration";
  SavedRegistration s;
  Eigen::Affine3d m = Eigen::Affine3d::Identity();
  m.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(0, 1, 1).normalized()).toRotationMatrix() *
               Eigen::Vector3d(1.0, 1.02, 0.98).asDiagonal();
  m.translation() = Eigen::Vector3d(0.01, 0.02, -0.03);
  s.placement = Placement::fromMatrix(m.matrix());
  s.source = "user";
  s.rms_mm = 0.8;
  s.inlier_ratio = 0.95;
  s.model.points = 1234;
  s.model.centroid = Eigen::Vector3d(0.1, -0.2, 0.05);
  s.volume = "/data/head.nii.gz";
  saveRegistration(path, s);
  const SavedRegistration r = loadRegistration(path);
  EXPECT_TRUE(r.placement.matrix().matrix().isApprox(m.matrix(), 1e-12));
  EXPECT_EQ(r.source, "user");
  EXPECT_TRUE(r.model.matches(s.model));
  EXPECT_EQ(r.volume, s.volume);
  // The temporary file cannot be made (a directory is in its way): the old file survives.
  ::mkdir((path + ".tmp").c_str(), 0755);
  SavedRegistration other = s;
  other.placement.translation.x() = 5;
  EXPECT_THROW(saveRegistration(path, other), std::runtime_error);
  EXPECT_NEAR(loadRegistration(path).placement.translation.x(), 0.01, 1e-12);
  ::rmdir((path + ".tmp").c_str());
  std::remove(path.c_str());
}

TEST(RegistrationFile, CorruptFilesAreRefusedWithTheFileNamed) {
  const std::string path = ::testing::TempDir() + "marvis_bad.registration";
  auto write = [&](const std::string& text) { std::ofstream(path) << text; };
  auto expectError = [&](const std::string& text, const std::string& needle) {
    write(text);
    try {
      loadRegistration(path);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  const std::string good_tail = "model_points: 10\nmodel_centroid: 0 0 0\n";
  expectError("garbage", "key: value");
  expectError("rotation: 1 0 0 0 1 0 0 0 1\nscale: 1 1 1\n" + good_tail, "translation");
  expectError("rotation: 1 0 0 0 1 0 0 0\nscale: 1 1 1\ntranslation: 0 0 0\n" + good_tail, "rotation");
  expectError("rotation: 1 0.5 0 0 1 0 0 0 1\nscale: 1 1 1\ntranslation: 0 0 0\n" + good_tail, "shears");
  expectError("rotation: 1 0 0 0 1 0 0 0 1\nscale: 1 0 1\ntranslation: 0 0 0\n" + good_tail, "zero scale");
  expectError("rotation: 1 0 0 0 1 0 0 0 1\nscale: 1 1 1\ntranslation: 0 nan 0\n" + good_tail, "translation");
  EXPECT_THROW(loadRegistration(path + ".missing"), std::runtime_error);
  std::remove(path.c_str());
}

}  // namespace
