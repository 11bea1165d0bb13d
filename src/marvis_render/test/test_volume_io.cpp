#include "marvis_render/volume_io.hpp"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdio>
#include <fstream>
#include <iterator>

using namespace marvis_render;

namespace {
const std::string kData = std::string(MARVIS_SHARED_DATA) + "/volumes/";

std::string tempPath(const std::string& name) { return ::testing::TempDir() + name; }

void writeText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void expectReadError(const std::string& path, const std::string& fragment) {
  try {
    readVolume(path);
    ADD_FAILURE() << "no error for " << path;
  } catch (const VolumeReadError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(VolumeIo, ReadsTheCtHeadMetaImage) {
  Volume v = readVolume(kData + "headsq_64x64x93_u16le.mhd");
  EXPECT_EQ(v.size, Eigen::Vector3i(64, 64, 93));
  EXPECT_NEAR(v.spacing.x(), 3.2, 1e-9);
  EXPECT_NEAR(v.spacing.z(), 1.5, 1e-9);
  ASSERT_EQ(v.data.size(), 64u * 64u * 93u);
  // Skin (about 500) and bone (about 1150) are both present.
  const float max = *std::max_element(v.data.begin(), v.data.end());
  EXPECT_GT(max, 1150.0f);
  // First voxel of the raw file, little-endian.
  const std::string raw = slurp(kData + "headsq_64x64x93_u16le.raw");
  EXPECT_EQ(v.data[0], float(uint8_t(raw[0]) | (uint8_t(raw[1]) << 8)));
}

TEST(VolumeIo, ReadsTheMriNiftiInLps) {
  Volume v = readVolume(kData + "chris_t1.nii.gz");
  EXPECT_EQ(v.size, Eigen::Vector3i(188, 256, 190));
  EXPECT_NEAR(v.spacing.x(), 0.88, 1e-6);
  // The file's sform is RAS-aligned; in LPS the first two axes flip.
  EXPECT_NEAR(v.direction(0, 0), -1.0, 1e-6);
  EXPECT_NEAR(v.direction(1, 1), -1.0, 1e-6);
  EXPECT_NEAR(v.direction(2, 2), 1.0, 1e-6);
  EXPECT_NEAR(v.origin.x(), 83.12, 1e-3);
  EXPECT_NEAR(v.origin.z(), -77.12, 1e-3);
}

TEST(VolumeIo, ReadsLocalMetaImageAndColin) {
  Volume mha = readVolume(kData + "HeadMRVolume.mha");
  EXPECT_EQ(mha.size, Eigen::Vector3i(48, 62, 42));
  EXPECT_NEAR(mha.spacing.y(), 4.0, 1e-9);
  Volume colin = readVolume(kData + "ch2.nii.gz");
  EXPECT_EQ(colin.size, Eigen::Vector3i(181, 217, 181));
}

TEST(VolumeIo, ClearErrorsForBadFiles) {
  expectReadError(tempPath("missing.nii.gz"), "not found");
  expectReadError(tempPath("volume.xyz"), "unknown format");

  // A truncated raw file behind a valid header.
  const std::string raw = slurp(kData + "headsq_64x64x93_u16le.raw");
  std::ofstream(tempPath("short.raw"), std::ios::binary) << raw.substr(0, raw.size() / 2);
  writeText(tempPath("short.mhd"),
            "NDims = 3\nDimSize = 64 64 93\nElementSpacing = 3.2 3.2 1.5\nElementType = MET_USHORT\n"
            "ElementDataFile = short.raw\n");
  expectReadError(tempPath("short.mhd"), "truncated");

  writeText(tempPath("huge.mhd"),
            "NDims = 3\nDimSize = 100000 100000 100000\nElementType = MET_UCHAR\nElementDataFile = x.raw\n");
  expectReadError(tempPath("huge.mhd"), "absurdly large");
  writeText(tempPath("type.mhd"),
            "NDims = 3\nDimSize = 2 2 2\nElementType = MET_LONG_LONG_COMPLEX\nElementDataFile = x.raw\n");
  expectReadError(tempPath("type.mhd"), "unsupported");
  writeText(tempPath("garbage.mha"), "\x01\x02 this is not a header\n");
  expectReadError(tempPath("garbage.mha"), "not a MetaImage");

  // A gzip stream cut in the middle, and a file that is not NIfTI at all.
  const std::string gz = slurp(kData + "chris_t1.nii.gz");
  std::ofstream(tempPath("cut.nii.gz"), std::ios::binary) << gz.substr(0, gz.size() / 3);
  expectReadError(tempPath("cut.nii.gz"), "cannot read volume");
  writeText(tempPath("text.nii"), std::string(400, 'x'));
  expectReadError(tempPath("text.nii"), "not a NIfTI-1");
}

// The clipping box of a flipped, anisotropic grid in metres: its eight corners are the index
// box's corners mapped to physical space, whatever sign the axes have.
TEST(VolumeGeometry, PhysicalBoxHoldsTheIndexBoxCorners) {
  Volume v;
  v.size = Eigen::Vector3i(11, 21, 31);
  v.spacing = Eigen::Vector3d(1, 2, 3);
  v.origin = Eigen::Vector3d(10, 20, 30);
  v.direction = Eigen::Vector3d(-1, 1, 1).asDiagonal();  // a left-handed index frame
  const Eigen::Vector3d lo(0, 0.5, 0.2), hi(1, 1, 0.6);
  const PhysicalBox box = physicalBox(v, lo, hi);
  EXPECT_NEAR(box.axes.determinant(), 1.0, 1e-12);
  EXPECT_NEAR(box.half_m.x(), 0.5 * 10 * 1e-3, 1e-12);
  EXPECT_NEAR(box.half_m.y(), 0.5 * 10 * 2e-3, 1e-12);
  EXPECT_NEAR(box.half_m.z(), 0.5 * 12 * 3e-3, 1e-12);
  const Eigen::Vector3d last(10, 20, 30);
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d f((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(), (k & 4) ? hi.z() : lo.z());
    const Eigen::Vector3d corner = v.indexToPhysical() * f.cwiseProduct(last) * 1e-3;
    const Eigen::Vector3d q = box.axes.transpose() * (corner - box.centre_m);
    EXPECT_NEAR((q.cwiseAbs() - box.half_m).cwiseAbs().maxCoeff(), 0.0, 1e-12) << k;
  }
}
