// ITK loading of every volume in ../shared/data/volumes (DICOM series included), checked
// against the package's own readers where both apply, and clear errors for bad files.
#include "marvis_render/volume_io.hpp"
#include "marvis_render/volume_itk.hpp"

#include <gtest/gtest.h>

#include <sys/stat.h>

#include <cmath>
#include <fstream>
#include <iterator>

using namespace marvis_render;

namespace {
const std::string kData = std::string(MARVIS_SHARED_DATA) + "/volumes/";

std::string tempPath(const std::string& name) { return ::testing::TempDir() + "itk_" + name; }

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void writeFile(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

void expectLoadError(const std::string& path, const std::string& fragment, std::size_t max_voxels = kMaxVoxels) {
  try {
    loadVolumeItk(path, max_voxels);
    ADD_FAILURE() << "no error for " << path;
  } catch (const VolumeReadError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
    EXPECT_NE(what.find(path), std::string::npos) << "the message names the file: " << what;
  }
}

// ITK and the package's own reader agree on geometry and voxels.
void expectSameAsOwnReader(const std::string& name) {
  SCOPED_TRACE(name);
  const Volume itk = loadVolumeItk(kData + name);
  const Volume own = readVolume(kData + name);
  ASSERT_EQ(itk.size, own.size);
  EXPECT_LT((itk.spacing - own.spacing).norm(), 1e-4);
  EXPECT_LT((itk.origin - own.origin).norm(), 1e-3);
  EXPECT_LT((itk.direction - own.direction).norm(), 1e-5);
  ASSERT_EQ(itk.data.size(), own.data.size());
  double max_diff = 0;
  for (std::size_t i = 0; i < itk.data.size(); ++i) max_diff = std::max(max_diff, double(std::abs(itk.data[i] - own.data[i])));
  EXPECT_EQ(max_diff, 0.0);
}
}  // namespace

TEST(VolumeItk, MetaImageAndNiftiMatchTheOwnReaders) {
  expectSameAsOwnReader("headsq_64x64x93_u16le.mhd");
  expectSameAsOwnReader("HeadMRVolume.mha");
  expectSameAsOwnReader("chris_t1.nii.gz");  // RAS sform: ITK's LPS must equal ours
  expectSameAsOwnReader("ch2.nii.gz");
}

TEST(VolumeItk, ReadsTheDicomSeriesWithItsGeometry) {
  const Volume v = loadVolumeItk(kData + "dicom_mr_brain");
  EXPECT_EQ(v.size, Eigen::Vector3i(256, 256, 20));
  EXPECT_NEAR(v.spacing.x(), 0.859, 1e-3);
  EXPECT_NEAR(v.spacing.y(), 0.859, 1e-3);
  // Slice distance from the positions (0020,0032): 5 mm slices with 2 mm gaps, 7.0 mm apart.
  EXPECT_NEAR(v.spacing.z(), 7.0, 0.01);
  EXPECT_NEAR(v.origin.x(), -110.5, 1e-3);
  EXPECT_NEAR(v.origin.z(), -72.7575, 1e-3);
  // Axial oblique: orthonormal direction cosines, not the identity.
  EXPECT_NEAR((v.direction.transpose() * v.direction - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-5);
  EXPECT_GT((v.direction - Eigen::Matrix3d::Identity()).norm(), 1e-3);
  // Slices are ordered along the slice normal: the third axis is the cross product.
  EXPECT_GT(v.direction.col(0).cross(v.direction.col(1)).dot(v.direction.col(2)), 0.99);
  const auto mm = std::minmax_element(v.data.begin(), v.data.end());
  EXPECT_GT(*mm.second, *mm.first + 100);
  // Nothing from the DICOM header but the geometry: the description names the folder only.
  EXPECT_NE(v.description.find("DICOM series, 20 slices"), std::string::npos) << v.description;
}

TEST(VolumeItk, ReadsNrrd) {
  // A detached NRRD header over the CT head's raw file, with a direction and origin.
  const std::string raw = kData + "headsq_64x64x93_u16le.raw";
  const std::string nhdr = tempPath("headsq.nhdr");
  writeFile(nhdr,
            "NRRD0004\ntype: unsigned short\ndimension: 3\nspace: left-posterior-superior\n"
            "sizes: 64 64 93\nspace directions: (0,3.2,0) (-3.2,0,0) (0,0,1.5)\nspace origin: (10,20,30)\n"
            "endian: little\nencoding: raw\ndata file: " + raw + "\n");
  const Volume v = loadVolumeItk(nhdr);
  const Volume ref = readVolume(kData + "headsq_64x64x93_u16le.mhd");
  EXPECT_EQ(v.size, ref.size);
  EXPECT_NEAR(v.spacing.x(), 3.2, 1e-6);
  EXPECT_NEAR(v.direction(1, 0), 1.0, 1e-9);
  EXPECT_NEAR(v.direction(0, 1), -1.0, 1e-9);
  EXPECT_NEAR(v.origin.z(), 30.0, 1e-9);
  EXPECT_EQ(v.data, ref.data);
}

TEST(VolumeItk, ClearErrorsForBadFiles) {
  expectLoadError(tempPath("missing.nii.gz"), "no such file");
  writeFile(tempPath("empty.nii"), "");
  expectLoadError(tempPath("empty.nii"), "empty file");
  writeFile(tempPath("notes.txt"), "this is not a volume\n");
  expectLoadError(tempPath("notes.txt"), "not a readable volume");
  writeFile(tempPath("garbage.nii"), std::string(1000, '\x7f'));
  expectLoadError(tempPath("garbage.nii"), "not a readable volume");

  // Truncated raw behind a valid MetaImage header.
  const std::string raw = slurp(kData + "headsq_64x64x93_u16le.raw");
  writeFile(tempPath("short.raw"), raw.substr(0, raw.size() / 2));
  writeFile(tempPath("short.mhd"),
            "ObjectType = Image\nNDims = 3\nDimSize = 64 64 93\nElementSpacing = 3.2 3.2 1.5\n"
            "ElementType = MET_USHORT\nElementDataFile = itk_short.raw\n");
  expectLoadError(tempPath("short.mhd"), "truncated");

  // A gzip stream cut in the middle.
  const std::string gz = slurp(kData + "chris_t1.nii.gz");
  writeFile(tempPath("cut.nii.gz"), gz.substr(0, gz.size() / 3));
  expectLoadError(tempPath("cut.nii.gz"), "truncated");

  // Absurdly large: a header claiming 10^15 voxels is refused before any allocation.
  writeFile(tempPath("huge.mhd"),
            "ObjectType = Image\nNDims = 3\nDimSize = 100000 100000 100000\nElementType = MET_UCHAR\n"
            "ElementDataFile = itk_short.raw\n");
  expectLoadError(tempPath("huge.mhd"), "absurdly large");
  expectLoadError(kData + "chris_t1.nii.gz", "absurdly large", 1000000);

  // Not a scalar volume.
  writeFile(tempPath("rgb.mha"),
            "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementNumberOfChannels = 3\nElementType = MET_UCHAR\n"
            "ElementDataFile = LOCAL\n" + std::string(24, '\x01'));
  expectLoadError(tempPath("rgb.mha"), "not a scalar volume");

  // A directory: without DICOM files, and a series with a truncated slice.
  const std::string empty_dir = tempPath("empty_dir");
  ::mkdir(empty_dir.c_str(), 0755);
  expectLoadError(empty_dir, "no DICOM series");
  const std::string bad_dir = tempPath("bad_dicom");
  ::mkdir(bad_dir.c_str(), 0755);
  for (int i = 1; i <= 20; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "brain_%03d.dcm", i);
    std::string bytes = slurp(kData + "dicom_mr_brain/" + name);
    if (i == 7) bytes.resize(bytes.size() / 2);
    writeFile(bad_dir + "/" + name, bytes);
  }
  expectLoadError(bad_dir, "truncated DICOM slice");
}
