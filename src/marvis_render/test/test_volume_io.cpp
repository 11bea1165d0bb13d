// The volume reader (ITK) on every volume of the shared data ($MARVIS_DATA/volumes), the DICOM series
// included and chosen by UID, and its clear errors for bad files.
#include "marvis_render/volume_io.hpp"

#include <gtest/gtest.h>

#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>

using namespace marvis_render;
using namespace std::string_literals;

namespace {
const std::string kData = std::string(MARVIS_SHARED_DATA) + "/volumes/";

std::string tempPath(const std::string& name) { return ::testing::TempDir() + "volume_io_" + name; }

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void writeFile(const std::string& path, const std::string& bytes) { std::ofstream(path, std::ios::binary) << bytes; }

VolumeReadOptions withMaxVoxels(std::size_t max_voxels) {
  VolumeReadOptions o;
  o.max_voxels = max_voxels;
  return o;
}

VolumeReadOptions withSeries(const std::string& uid) {
  VolumeReadOptions o;
  o.series_uid = uid;
  return o;
}

void expectLoadError(const std::string& path, const std::string& fragment, const VolumeReadOptions& options = {}) {
  try {
    readVolume(path, options);
    ADD_FAILURE() << "no error for " << path;
  } catch (const VolumeReadError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
    EXPECT_NE(what.find(path), std::string::npos) << "the message names the file: " << what;
  }
}

std::string sliceName(int i) {
  char name[32];
  std::snprintf(name, sizeof name, "brain_%03d.dcm", i);
  return name;
}

// The value of the Series Instance UID (0020,000E) in an explicit-VR little-endian slice, as
// (offset, length) in its bytes.
std::pair<std::size_t, std::size_t> seriesUidField(const std::string& bytes) {
  const std::size_t at = bytes.find(std::string("\x20\x00\x0e\x00UI", 6));
  if (at == std::string::npos) return {0, 0};
  return {at + 8, std::size_t(uint8_t(bytes[at + 6])) | std::size_t(uint8_t(bytes[at + 7])) << 8};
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

TEST(VolumeIo, ReadsTheDicomSeriesWithItsGeometry) {
  const Volume v = readVolume(kData + "dicom_mr_brain");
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

// Two series in one directory (the brain's first 8 slices given another Series Instance
// UID): the larger one by default, either by its UID, and an unknown UID lists both.
TEST(VolumeIo, ChoosesADicomSeriesByUid) {
  const std::string dir = tempPath("two_series");
  ::mkdir(dir.c_str(), 0755);
  std::string uid_a, uid_b;
  for (int i = 1; i <= 20; ++i) {
    std::string bytes = slurp(kData + "dicom_mr_brain/" + sliceName(i));
    const auto [at, length] = seriesUidField(bytes);
    ASSERT_GT(length, 2u) << sliceName(i);
    std::string uid = bytes.substr(at, length);
    uid.erase(uid.find_last_not_of(std::string(" \0", 2)) + 1);
    uid_a = uid;
    if (i <= 8) {
      uid.back() = uid.back() == '9' ? '8' : '9';
      bytes.replace(at, uid.size(), uid);
      uid_b = uid;
    }
    writeFile(dir + "/" + sliceName(i), bytes);
  }
  ASSERT_NE(uid_a, uid_b);

  const Volume largest = readVolume(dir);
  EXPECT_EQ(largest.size.z(), 12);
  EXPECT_NE(largest.description.find("the largest of 2 series"), std::string::npos) << largest.description;
  EXPECT_EQ(readVolume(dir, withSeries(uid_a)).size.z(), 12);
  const Volume b = readVolume(dir, withSeries(uid_b));
  EXPECT_EQ(b.size.z(), 8);
  EXPECT_NE(b.description.find(uid_b), std::string::npos) << b.description;

  try {
    readVolume(dir, withSeries("1.2.3"));
    ADD_FAILURE() << "no error for an unknown series UID";
  } catch (const VolumeReadError& e) {
    const std::string what = e.what();
    for (const std::string& part :
         {dir, "no DICOM series with UID 1.2.3"s, uid_a + " (12 slices)", uid_b + " (8 slices)"})
      EXPECT_NE(what.find(part), std::string::npos) << part << " in: " << what;
  }
  expectLoadError(dir + "/" + sliceName(1), "this is a file", withSeries(uid_a));
}

TEST(VolumeIo, ReadsNrrd) {
  // A detached NRRD header over the CT head's raw file, with a direction and origin.
  const std::string raw = kData + "headsq_64x64x93_u16le.raw";
  const std::string nhdr = tempPath("headsq.nhdr");
  writeFile(nhdr,
            "NRRD0004\ntype: unsigned short\ndimension: 3\nspace: left-posterior-superior\n"
            "sizes: 64 64 93\nspace directions: (0,3.2,0) (-3.2,0,0) (0,0,1.5)\nspace origin: (10,20,30)\n"
            "endian: little\nencoding: raw\ndata file: " +
                raw + "\n");
  const Volume v = readVolume(nhdr);
  const Volume ref = readVolume(kData + "headsq_64x64x93_u16le.mhd");
  EXPECT_EQ(v.size, ref.size);
  EXPECT_NEAR(v.spacing.x(), 3.2, 1e-6);
  EXPECT_NEAR(v.direction(1, 0), 1.0, 1e-9);
  EXPECT_NEAR(v.direction(0, 1), -1.0, 1e-9);
  EXPECT_NEAR(v.origin.z(), 30.0, 1e-9);
  EXPECT_EQ(v.data, ref.data);
}

TEST(VolumeIo, ClearErrorsForBadFiles) {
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
            "ElementType = MET_USHORT\nElementDataFile = volume_io_short.raw\n");
  expectLoadError(tempPath("short.mhd"), "truncated");

  // A gzip stream cut in the middle.
  const std::string gz = slurp(kData + "chris_t1.nii.gz");
  writeFile(tempPath("cut.nii.gz"), gz.substr(0, gz.size() / 3));
  expectLoadError(tempPath("cut.nii.gz"), "truncated");

  // Absurdly large: a header claiming 10^15 voxels is refused before any allocation.
  writeFile(tempPath("huge.mhd"),
            "ObjectType = Image\nNDims = 3\nDimSize = 100000 100000 100000\nElementType = MET_UCHAR\n"
            "ElementDataFile = volume_io_short.raw\n");
  expectLoadError(tempPath("huge.mhd"), "absurdly large");
  expectLoadError(kData + "chris_t1.nii.gz", "absurdly large", withMaxVoxels(1000000));

  // Not a scalar volume.
  writeFile(tempPath("rgb.mha"),
            "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementNumberOfChannels = 3\nElementType = MET_UCHAR\n"
            "ElementDataFile = LOCAL\n" +
                std::string(24, '\x01'));
  expectLoadError(tempPath("rgb.mha"), "not a scalar volume");

  // A directory: without DICOM files, and a series with a truncated slice.
  const std::string empty_dir = tempPath("empty_dir");
  ::mkdir(empty_dir.c_str(), 0755);
  expectLoadError(empty_dir, "no DICOM series");
  const std::string bad_dir = tempPath("bad_dicom");
  ::mkdir(bad_dir.c_str(), 0755);
  for (int i = 1; i <= 20; ++i) {
    std::string bytes = slurp(kData + "dicom_mr_brain/" + sliceName(i));
    if (i == 7) bytes.resize(bytes.size() / 2);
    writeFile(bad_dir + "/" + sliceName(i), bytes);
  }
  expectLoadError(bad_dir, "truncated or corrupt DICOM file");
  // A slice whose pixel data claims 2 GB (GDCM would allocate them before reading; found by
  // fuzz_volume_dicom): refused from the file's own length, alone and in a series.
  std::string huge = slurp(kData + "dicom_mr_brain/" + sliceName(2));
  const std::size_t pixels = huge.rfind(std::string("\xe0\x7f\x10\x00", 4));
  ASSERT_NE(pixels, std::string::npos);
  ASSERT_EQ(huge.substr(pixels + 4, 2), "OW");
  huge.replace(pixels + 8, 4, std::string("\x00\x00\x00\x80", 4));
  writeFile(tempPath("huge_claim.dcm"), huge);
  expectLoadError(tempPath("huge_claim.dcm"), "(7FE0,0010) claims 2147483648 bytes");
  writeFile(bad_dir + "/" + sliceName(7), huge);
  expectLoadError(bad_dir, "claims 2147483648 bytes");
}

// Two files that crashed Debian's libraries (found by make fuzz): a DICOM meta header with an
// element of undefined length (GDCM asserts) and a MetaImage whose data file begins with
// "LIST" but is no list (MetaIO frees a pointer it never allocated). Both are refused first.
TEST(VolumeIo, RefusesWhatCrashedGdcmAndMetaIo) {
  const std::string corpus = std::string(MARVIS_FUZZ_CORPUS) + "/";
  const std::string dicom = tempPath("meta_undefined.dcm"), meta = tempPath("bad_list.mha");
  writeFile(dicom, slurp(corpus + "fuzz_volume_dicom/regression-crash-b3822fc7f260d3b5a20fab3a52c7067dab950641"));
  writeFile(meta, slurp(corpus + "fuzz_volume_metaimage/regression-crash-40ff438cc6528605d199fac5934a670b190d799b"));
  VolumeReadOptions here;
  here.isolated = false;
  for (const VolumeReadOptions& options : {VolumeReadOptions{}, here}) {
    expectLoadError(dicom, "group 0002 has an undefined length", options);
    expectLoadError(meta, "is neither LIST nor a file name", options);
  }
  // A well-formed LIST whose second slice is missing: MetaIO's crash again, refused first.
  std::remove(tempPath("slice1.raw").c_str());  // an earlier run's
  writeFile(tempPath("slice0.raw"), std::string(4, '\0'));
  writeFile(tempPath("list.mhd"),
            "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n"
            "ElementDataFile = LIST 2D\nvolume_io_slice0.raw\nvolume_io_slice1.raw\n");
  expectLoadError(tempPath("list.mhd"), "volume_io_slice1.raw does not exist", here);
  writeFile(tempPath("slice1.raw"), std::string(4, '\1'));
  const Volume listed = readVolume(tempPath("list.mhd"));
  EXPECT_EQ(listed.size, Eigen::Vector3i(2, 2, 2));
  EXPECT_EQ(listed.at(1, 1, 1), 1.0f);
}

// The volume is parsed in a child process (marvis_volume_reader) and arrives intact.
TEST(VolumeIo, ReadsInAChildProcess) {
  ASSERT_FALSE(volumeReaderProgram().empty()) << "this build's marvis_volume_reader is missing";
  VolumeReadOptions here;
  here.isolated = false;
  const std::string path = kData + "headsq_64x64x93_u16le.mhd";
  const Volume child = readVolume(path), local = readVolume(path, here);
  EXPECT_EQ(child.size, local.size);
  EXPECT_EQ(child.spacing, local.spacing);
  EXPECT_EQ(child.origin, local.origin);
  EXPECT_EQ(child.direction, local.direction);
  EXPECT_EQ(child.description, local.description);
  EXPECT_TRUE(child.data == local.data);
  // Its errors are the reader's own.
  expectLoadError(tempPath("missing.mha"), "no such file");
  expectLoadError(kData + "chris_t1.nii.gz", "absurdly large", withMaxVoxels(1000000));
}

// Whatever the child does, the caller gets an error naming the file and goes on: a crash, an
// exit without an answer, a cut answer, and a reader that never finishes.
TEST(VolumeIo, AReaderThatCrashesOrHangsIsAnError) {
  const std::string path = kData + "headsq_64x64x93_u16le.mhd";
  const auto withReader = [&](const std::string& name, const std::string& script, const std::string& fragment,
                              double timeout_s = 60) {
    const std::string program = tempPath(name);
    writeFile(program, "#!/bin/sh\n" + script + "\n");
    ::chmod(program.c_str(), 0755);
    ::setenv("MARVIS_VOLUME_READER", program.c_str(), 1);
    VolumeReadOptions options;
    options.timeout_s = timeout_s;
    expectLoadError(path, fragment, options);
    ::unsetenv("MARVIS_VOLUME_READER");
  };
  withReader("segv.sh", "kill -SEGV $$", "the volume reader crashed on it (signal 11");
  withReader("abort.sh", "kill -ABRT $$", "crashed on it (signal 6");
  withReader("silent.sh", "exit 3", "stopped without an answer (exit status 3)");
  withReader("cut.sh", "printf 'V\\001\\000' >&3; exit 0", "stopped without an answer (exit status 0)");
  const auto start = std::chrono::steady_clock::now();
  withReader("hang.sh", "exec sleep 30", "not read within 1 s", 1.0);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(10)) << "the hung reader was stopped";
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
