#include "marvis_render/volume_io.hpp"

#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

namespace marvis_render {
namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw VolumeReadError("cannot read volume '" + path + "': " + what);
}

bool endsWith(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  return std::equal(suffix.rbegin(), suffix.rend(), s.rbegin(),
                    [](char a, char b) { return std::tolower(a) == std::tolower(b); });
}

std::string directoryOf(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? std::string(".") : path.substr(0, slash);
}

enum class Sample { U8, I8, U16, I16, U32, I32, F32, F64 };

std::size_t bytesOf(Sample s) {
  switch (s) {
    case Sample::U8: case Sample::I8: return 1;
    case Sample::U16: case Sample::I16: return 2;
    case Sample::U32: case Sample::I32: case Sample::F32: return 4;
    case Sample::F64: return 8;
  }
  return 0;
}

template <typename T>
T loadSample(const unsigned char* p, bool swap) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (swap) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

// Converts raw samples to float, honouring byte order.
void convertSamples(const std::vector<unsigned char>& raw, Sample type, bool swap,
                    std::vector<float>& out) {
  const std::size_t n = out.size(), b = bytesOf(type);
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char* p = raw.data() + i * b;
    switch (type) {
      case Sample::U8: out[i] = p[0]; break;
      case Sample::I8: out[i] = static_cast<int8_t>(p[0]); break;
      case Sample::U16: out[i] = loadSample<uint16_t>(p, swap); break;
      case Sample::I16: out[i] = loadSample<int16_t>(p, swap); break;
      case Sample::U32: out[i] = static_cast<float>(loadSample<uint32_t>(p, swap)); break;
      case Sample::I32: out[i] = static_cast<float>(loadSample<int32_t>(p, swap)); break;
      case Sample::F32: out[i] = loadSample<float>(p, swap); break;
      case Sample::F64: out[i] = static_cast<float>(loadSample<double>(p, swap)); break;
    }
  }
}

void checkSize(const std::string& path, const Eigen::Vector3i& size) {
  if ((size.array() <= 0).any()) fail(path, "non-positive dimensions");
  const double n = double(size.x()) * size.y() * size.z();
  if (n > double(kMaxVoxels)) fail(path, "absurdly large (" + std::to_string(n) + " voxels)");
}

void checkFinite(const std::string& path, const Volume& v) {
  if (!v.spacing.allFinite() || (v.spacing.array() <= 0).any()) fail(path, "invalid voxel spacing");
  if (!v.origin.allFinite() || !v.direction.allFinite()) fail(path, "invalid origin or direction");
  if (std::abs(v.direction.determinant()) < 1e-6) fail(path, "degenerate direction cosines");
}

// ---- MetaImage ----------------------------------------------------------------------

std::vector<double> numbers(const std::string& text) {
  std::istringstream in(text);
  std::vector<double> v;
  double x;
  while (in >> x) v.push_back(x);
  return v;
}

bool isTrue(const std::string& s) {
  std::string l = s;
  std::transform(l.begin(), l.end(), l.begin(), ::tolower);
  return l.rfind("true", 0) == 0 || l == "1";
}

Sample metaType(const std::string& path, const std::string& name) {
  static const std::map<std::string, Sample> types = {
      {"MET_UCHAR", Sample::U8},  {"MET_CHAR", Sample::I8},   {"MET_USHORT", Sample::U16},
      {"MET_SHORT", Sample::I16}, {"MET_UINT", Sample::U32},  {"MET_INT", Sample::I32},
      {"MET_FLOAT", Sample::F32}, {"MET_DOUBLE", Sample::F64}};
  auto it = types.find(name);
  if (it == types.end()) fail(path, "unsupported MetaImage ElementType '" + name + "'");
  return it->second;
}

std::vector<unsigned char> inflate(const std::string& path, const std::vector<unsigned char>& packed,
                                   std::size_t expected) {
  std::vector<unsigned char> out(expected);
  uLongf len = expected;
  if (uncompress(out.data(), &len, packed.data(), packed.size()) != Z_OK || len != expected)
    fail(path, "compressed data is corrupt or truncated");
  return out;
}

}  // namespace

Volume readMetaImage(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "file not found or not readable");
  std::map<std::string, std::string> header;
  std::string line;
  while (std::getline(in, line)) {
    const auto eq = line.find('=');
    if (eq == std::string::npos) fail(path, "not a MetaImage header (line without '=')");
    auto trim = [](std::string s) {
      s.erase(0, s.find_first_not_of(" \t\r"));
      s.erase(s.find_last_not_of(" \t\r") + 1);
      return s;
    };
    const std::string key = trim(line.substr(0, eq)), value = trim(line.substr(eq + 1));
    header[key] = value;
    if (key == "ElementDataFile") break;
    if (header.size() > 200) fail(path, "header too long");
  }
  auto get = [&](const std::string& key) -> std::string {
    auto it = header.find(key);
    return it == header.end() ? std::string() : it->second;
  };
  if (get("ElementDataFile").empty()) fail(path, "no ElementDataFile in header");
  if (!get("NDims").empty() && get("NDims") != "3") fail(path, "only 3-D volumes are supported");
  if (!get("ElementNumberOfChannels").empty() && get("ElementNumberOfChannels") != "1")
    fail(path, "only single-channel volumes are supported");
  const auto dims = numbers(get("DimSize"));
  if (dims.size() != 3) fail(path, "DimSize must have three values");
  Volume v;
  v.size = Eigen::Vector3i(int(dims[0]), int(dims[1]), int(dims[2]));
  checkSize(path, v.size);
  auto spacing = numbers(get("ElementSpacing"));
  if (spacing.empty()) spacing = numbers(get("ElementSize"));
  if (!spacing.empty() && spacing.size() != 3) fail(path, "ElementSpacing must have three values");
  if (spacing.size() == 3) v.spacing = Eigen::Vector3d(spacing[0], spacing[1], spacing[2]);
  auto offset = numbers(get("Offset"));
  if (offset.empty()) offset = numbers(get("Position"));
  if (offset.empty()) offset = numbers(get("Origin"));
  if (offset.size() == 3) v.origin = Eigen::Vector3d(offset[0], offset[1], offset[2]);
  auto matrix = numbers(get("TransformMatrix"));
  if (matrix.empty()) matrix = numbers(get("Orientation"));
  if (matrix.empty()) matrix = numbers(get("Rotation"));
  if (matrix.size() == 9)  // each triple is the physical direction of one index axis
    for (int c = 0; c < 3; ++c)
      v.direction.col(c) = Eigen::Vector3d(matrix[3 * c], matrix[3 * c + 1], matrix[3 * c + 2]);
  checkFinite(path, v);

  const Sample type = metaType(path, get("ElementType"));
  const bool msb = isTrue(get("ElementByteOrderMSB")) || isTrue(get("BinaryDataByteOrderMSB"));
  const std::size_t expected = v.voxelCount() * bytesOf(type);
  const bool compressed = isTrue(get("CompressedData"));

  std::vector<unsigned char> raw;
  const std::string file = get("ElementDataFile");
  std::ifstream data_file;
  std::istream* data = &in;
  if (file != "LOCAL" && file != "Local" && file != "local") {
    const std::string data_path = file.front() == '/' ? file : directoryOf(path) + "/" + file;
    data_file.open(data_path, std::ios::binary);
    if (!data_file) fail(path, "data file '" + data_path + "' not found");
    data = &data_file;
    const auto skip = numbers(get("HeaderSize"));
    if (!skip.empty() && skip[0] > 0) data_file.seekg(std::streamoff(skip[0]));
  }
  raw.assign(std::istreambuf_iterator<char>(*data), std::istreambuf_iterator<char>());
  if (compressed) raw = inflate(path, raw, expected);
  if (raw.size() < expected)
    fail(path, "truncated: " + std::to_string(raw.size()) + " of " + std::to_string(expected) +
                   " data bytes");
  v.data.resize(v.voxelCount());
  convertSamples(raw, type, msb, v.data);
  v.description = path.substr(path.find_last_of('/') + 1) + " (MetaImage)";
  return v;
}

// ---- NIfTI-1 --------------------------------------------------------------------------

namespace {

std::vector<unsigned char> readMaybeGzipped(const std::string& path) {
  gzFile f = gzopen(path.c_str(), "rb");
  if (!f) fail(path, "file not found or not readable");
  std::vector<unsigned char> bytes;
  unsigned char buf[1 << 16];
  int n;
  while ((n = gzread(f, buf, sizeof(buf))) > 0) {
    bytes.insert(bytes.end(), buf, buf + n);
    if (bytes.size() > kMaxVoxels * 8) {
      gzclose(f);
      fail(path, "absurdly large file");
    }
  }
  int err = 0;
  const char* msg = gzerror(f, &err);
  const bool bad = n < 0 || (err != Z_OK && err != Z_STREAM_END);
  const std::string why = bad ? std::string(msg ? msg : "read error") : std::string();
  gzclose(f);
  if (bad) fail(path, "corrupt or truncated compressed data (" + why + ")");
  return bytes;
}

template <typename T>
T field(const std::vector<unsigned char>& h, std::size_t offset, bool swap) {
  return loadSample<T>(h.data() + offset, swap);
}

Sample niftiType(const std::string& path, int code) {
  switch (code) {
    case 2: return Sample::U8;
    case 4: return Sample::I16;
    case 8: return Sample::I32;
    case 16: return Sample::F32;
    case 64: return Sample::F64;
    case 256: return Sample::I8;
    case 512: return Sample::U16;
    case 768: return Sample::U32;
  }
  fail(path, "unsupported NIfTI datatype " + std::to_string(code));
}

}  // namespace

Volume readNifti(const std::string& path) {
  const std::vector<unsigned char> bytes = readMaybeGzipped(path);
  if (bytes.size() < 348) fail(path, "shorter than a NIfTI-1 header");
  bool swap = false;
  if (field<int32_t>(bytes, 0, false) != 348) {
    if (field<int32_t>(bytes, 0, true) != 348) fail(path, "not a NIfTI-1 file (sizeof_hdr != 348)");
    swap = true;
  }
  if (std::memcmp(bytes.data() + 344, "n+1", 4) != 0)
    fail(path, "only single-file NIfTI-1 (.nii, magic n+1) is supported");
  int16_t dim[8];
  for (int i = 0; i < 8; ++i) dim[i] = field<int16_t>(bytes, 40 + 2 * i, swap);
  if (dim[0] < 3 || dim[0] > 7) fail(path, "dim[0] must be 3..7");
  for (int i = 4; i <= dim[0]; ++i)
    if (dim[i] > 1) fail(path, "only 3-D volumes are supported (time series found)");
  Volume v;
  v.size = Eigen::Vector3i(dim[1], dim[2], dim[3]);
  checkSize(path, v.size);
  const Sample type = niftiType(path, field<int16_t>(bytes, 70, swap));
  float pixdim[8];
  for (int i = 0; i < 8; ++i) pixdim[i] = field<float>(bytes, 76 + 4 * i, swap);
  const float vox_offset = field<float>(bytes, 108, swap);
  const float slope = field<float>(bytes, 112, swap), inter = field<float>(bytes, 116, swap);
  const int16_t qform_code = field<int16_t>(bytes, 252, swap);
  const int16_t sform_code = field<int16_t>(bytes, 254, swap);

  // NIfTI's world space is RAS; MARVIS keeps physical coordinates in LPS (as DICOM and
  // ITK do), so x and y are negated.
  const Eigen::Matrix3d ras_to_lps = Eigen::Vector3d(-1, -1, 1).asDiagonal();
  Eigen::Matrix3d linear;
  Eigen::Vector3d offset;
  if (sform_code > 0) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) linear(r, c) = field<float>(bytes, 280 + 16 * r + 4 * c, swap);
      offset(r) = field<float>(bytes, 280 + 16 * r + 12, swap);
    }
  } else if (qform_code > 0) {
    const double b = field<float>(bytes, 256, swap), c = field<float>(bytes, 260, swap),
                 d = field<float>(bytes, 264, swap);
    const double a = std::sqrt(std::max(0.0, 1.0 - (b * b + c * c + d * d)));
    const Eigen::Matrix3d r = Eigen::Quaterniond(a, b, c, d).normalized().toRotationMatrix();
    const double qfac = pixdim[0] < 0 ? -1.0 : 1.0;
    linear = r * Eigen::Vector3d(pixdim[1], pixdim[2], qfac * pixdim[3]).asDiagonal();
    offset = Eigen::Vector3d(field<float>(bytes, 268, swap), field<float>(bytes, 272, swap),
                             field<float>(bytes, 276, swap));
  } else {
    linear = Eigen::Vector3d(pixdim[1], pixdim[2], pixdim[3]).asDiagonal();
    offset.setZero();
  }
  linear = ras_to_lps * linear;
  offset = ras_to_lps * offset;
  for (int c = 0; c < 3; ++c) {
    v.spacing(c) = linear.col(c).norm();
    if (v.spacing(c) > 0) v.direction.col(c) = linear.col(c) / v.spacing(c);
  }
  v.origin = offset;
  checkFinite(path, v);

  const std::size_t start = vox_offset >= 348 ? std::size_t(vox_offset) : 352;
  const std::size_t expected = v.voxelCount() * bytesOf(type);
  if (bytes.size() < start + expected)
    fail(path, "truncated: " + std::to_string(bytes.size() - std::min(bytes.size(), start)) +
                   " of " + std::to_string(expected) + " data bytes");
  std::vector<unsigned char> raw(bytes.begin() + start, bytes.begin() + start + expected);
  v.data.resize(v.voxelCount());
  convertSamples(raw, type, swap, v.data);
  if (slope != 0.0f && std::isfinite(slope) && std::isfinite(inter) && (slope != 1.0f || inter != 0.0f))
    for (float& x : v.data) x = x * slope + inter;
  v.description = path.substr(path.find_last_of('/') + 1) + " (NIfTI-1)";
  return v;
}

Volume readVolume(const std::string& path) {
  if (endsWith(path, ".mhd") || endsWith(path, ".mha")) return readMetaImage(path);
  if (endsWith(path, ".nii") || endsWith(path, ".nii.gz")) return readNifti(path);
  fail(path, "unknown format (expected .mhd, .mha, .nii or .nii.gz)");
}

}  // namespace marvis_render
