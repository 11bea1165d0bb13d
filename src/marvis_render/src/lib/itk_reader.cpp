#include "itk_reader.hpp"

#include <itkGDCMImageIO.h>
#include <itkGDCMImageIOFactory.h>
#include <itkGDCMSeriesFileNames.h>
#include <itkImage.h>
#include <itkImageFileReader.h>
#include <itkImageIOFactory.h>
#include <itkImageSeriesReader.h>
#include <itkMetaImageIOFactory.h>
#include <itkNiftiImageIOFactory.h>
#include <itkMetaImageIO.h>
#include <itkNiftiImageIO.h>
#include <itkNrrdImageIO.h>
#include <itkNrrdImageIOFactory.h>

#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmReader.h>
#include <gdcmStringFilter.h>
#include <gdcmTrace.h>
#include <zlib.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include <algorithm>
#include <cctype>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include <mutex>
#include <set>
#include <sstream>

namespace marvis_render::itk_reader {
namespace {

using ImageType = itk::Image<float, 3>;

void registerReaders() {
  // Explicit registration: no dependence on ITK's CMake-generated factory manager.
  static std::once_flag once;
  std::call_once(once, [] {
    itk::NiftiImageIOFactory::RegisterOneFactory();
    itk::NrrdImageIOFactory::RegisterOneFactory();
    itk::MetaImageIOFactory::RegisterOneFactory();
    itk::GDCMImageIOFactory::RegisterOneFactory();
    // GDCM warns on stderr for every odd data element: a file padded with zeros (the shared
    // series' first slice) printed six million lines and took 19 s. Problems are thrown, not printed.
    gdcm::Trace::WarningOff();
    gdcm::Trace::DebugOff();
    itk::Object::GlobalWarningDisplayOff();  // ITK's warnings (no series found, ...) likewise
  });
}

[[noreturn]] void fail(const std::string& path, const std::string& what) { throw ItkError(path + ": " + what); }

// ITK's messages name the source file and line first; the last line says what went wrong.
std::string itkReason(const itk::ExceptionObject& e) {
  std::string d = e.GetDescription();
  while (!d.empty() && (d.back() == '\n' || d.back() == ' ')) d.pop_back();
  return d.empty() ? "ITK could not read it" : d;
}

void checkSize(const std::string& path, const std::array<std::size_t, 3>& dims, std::size_t max_voxels) {
  double voxels = 1;
  for (std::size_t d : dims) {
    if (d < 1) fail(path, "a dimension is 0");
    voxels *= double(d);
  }
  if (voxels > double(max_voxels)) {
    std::ostringstream s;
    s << "absurdly large volume (" << dims[0] << " x " << dims[1] << " x " << dims[2] << " voxels, limit " << max_voxels
      << ")";
    fail(path, s.str());
  }
}

PlainVolume toPlain(ImageType* image, const std::string& description) {
  PlainVolume v;
  const auto region = image->GetLargestPossibleRegion();
  std::size_t count = 1;
  for (int a = 0; a < 3; ++a) {
    v.size[a] = int(region.GetSize()[a]);
    count *= region.GetSize()[a];
    v.spacing[a] = image->GetSpacing()[a];
    v.origin[a] = image->GetOrigin()[a];
    for (int b = 0; b < 3; ++b) v.direction[3 * a + b] = image->GetDirection()(a, b);
  }
  const float* p = image->GetBufferPointer();
  v.data.assign(p, p + count);
  v.description = description;
  return v;
}

std::uintmax_t fileSize(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  return in ? std::uintmax_t(in.tellg()) : 0;
}

std::string folderOf(const std::string& path) {
  const auto slash = path.rfind('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

// A data file named in a header: absolute, or beside the header.
std::string besideHeader(const std::string& header, const std::string& name) {
  return name[0] == '/' ? name : folderOf(header) + name;
}

std::string trimmed(std::string t) {
  t.erase(0, t.find_first_not_of(" \t"));
  t.erase(t.find_last_not_of(" \t") + 1);
  return t;
}

// Decompressed length of a gzip file, or of a plain file (gzread passes those through).
std::uintmax_t inflatedSize(const std::string& path) {
  gzFile f = gzopen(path.c_str(), "rb");
  if (!f) return 0;
  std::vector<char> buffer(1 << 16);
  std::uintmax_t total = 0;
  for (int n; (n = gzread(f, buffer.data(), unsigned(buffer.size()))) > 0;) total += std::uintmax_t(n);
  int err = Z_OK;
  gzerror(f, &err);
  gzclose(f);
  return err == Z_OK || err == Z_STREAM_END ? total : 0;
}

// ITK's MetaImage and NIfTI readers accept short data silently (MetaIO only prints a line),
// so the bytes behind the header are counted here.
void checkDataPresent(itk::ImageIOBase* io, const std::string& path) {
  const std::uintmax_t needed = io->GetImageSizeInBytes();
  auto require = [&](std::uintmax_t available, const std::string& where) {
    if (available < needed)
      fail(path, "truncated: " + where + " holds " + std::to_string(available) + " bytes of voxel data, " +
                     std::to_string(needed) + " needed");
  };
  if (auto* meta = dynamic_cast<itk::MetaImageIO*>(io)) {
    MetaImage* m = meta->GetMetaImagePointer();
    if (m->CompressedData()) return;  // zlib reports a cut stream itself
    const std::string data = m->ElementDataFileName();
    if (data == "LOCAL" || data.empty()) {
      const std::uintmax_t size = fileSize(path);
      require(size > std::uintmax_t(m->HeaderSize()) ? size - m->HeaderSize() : 0, "the file");
    } else if (data.find('%') == std::string::npos && data.rfind("LIST", 0) != 0) {
      const std::string file = besideHeader(path, data);
      require(fileSize(file), file);
    }
  } else if (dynamic_cast<itk::NiftiImageIO*>(io)) {
    // Single-file NIfTI: 352-byte header and extensions, then the voxels.
    const std::string lower = path.size() >= 7 ? path.substr(path.size() - 7) : path;
    if (lower.find(".nii") == std::string::npos) return;  // .hdr/.img pairs
    const std::uintmax_t total = inflatedSize(path);
    require(total > 352 ? total - 352 : 0, "the file");
  }
}

// ITK's NIfTI reader aborts the process (vnl's assert_finite) on a header whose voxel sizes or
// orientation are not finite, so those fields are read here first: NIfTI-1 (348-byte header,
// floats) or NIfTI-2 (540 bytes, doubles), either byte order, gzip or plain (gzread reads both).
void checkNiftiHeader(const std::string& path) {
  gzFile f = gzopen(path.c_str(), "rb");
  if (!f) fail(path, "cannot open");
  unsigned char h[540] = {};
  const int n = gzread(f, h, sizeof(h));
  gzclose(f);
  if (n < 348) fail(path, "truncated NIfTI header (" + std::to_string(std::max(n, 0)) + " bytes)");
  int32_t sizeof_hdr;
  std::memcpy(&sizeof_hdr, h, 4);
  const bool swapped = sizeof_hdr != 348 && sizeof_hdr != 540;
  if (swapped) sizeof_hdr = int32_t(__builtin_bswap32(uint32_t(sizeof_hdr)));
  if (sizeof_hdr != 348 && sizeof_hdr != 540)
    fail(path, "corrupt NIfTI header (sizeof_hdr " + std::to_string(sizeof_hdr) + ", not 348 or 540)");
  if (sizeof_hdr == 540 && n < 540) fail(path, "truncated NIfTI-2 header");
  const auto number = [&](int offset) -> double {
    if (sizeof_hdr == 348) {
      uint32_t bits;
      std::memcpy(&bits, h + offset, 4);
      if (swapped) bits = __builtin_bswap32(bits);
      float v;
      std::memcpy(&v, &bits, 4);
      return v;
    }
    uint64_t bits;
    std::memcpy(&bits, h + offset, 8);
    if (swapped) bits = __builtin_bswap64(bits);
    double v;
    std::memcpy(&v, &bits, 8);
    return v;
  };
  // pixdim[0..7]; quatern_b, c, d and qoffset_x, y, z; srow_x, srow_y, srow_z.
  const int pixdim = sizeof_hdr == 348 ? 76 : 104, quatern = sizeof_hdr == 348 ? 256 : 352;
  const int width = sizeof_hdr == 348 ? 4 : 8;
  // Finite is not enough: products of huge values overflow inside ITK's orientation. 1e9 mm
  // bounds any voxel size, offset or matrix entry of a real scan.
  const auto plausible = [](double v) { return std::isfinite(v) && std::abs(v) <= 1e9; };
  for (int i = 0; i < 8; ++i)
    if (!plausible(number(pixdim + i * width))) fail(path, "NIfTI header with an absurd voxel size");
  for (int i = 0; i < 6 + 12; ++i)
    if (!plausible(number(quatern + i * width))) fail(path, "NIfTI header with an absurd orientation or origin");
  // Degenerate axes: ITK normalises each axis, and 0 / 0 gives NaN (then the same abort).
  const auto integer = [&](int offset, int bytes) -> int64_t {
    if (bytes == 2) {
      uint16_t v;
      std::memcpy(&v, h + offset, 2);
      return int16_t(swapped ? __builtin_bswap16(v) : v);
    }
    if (bytes == 4) {
      uint32_t v;
      std::memcpy(&v, h + offset, 4);
      return int32_t(swapped ? __builtin_bswap32(v) : v);
    }
    uint64_t v;
    std::memcpy(&v, h + offset, 8);
    return int64_t(swapped ? __builtin_bswap64(v) : v);
  };
  const bool v1 = sizeof_hdr == 348;
  const int64_t ndim = integer(v1 ? 40 : 16, v1 ? 2 : 8);
  for (int64_t i = 1; i <= std::min<int64_t>(ndim, 3); ++i)
    if (!(std::abs(number(pixdim + int(i) * width)) >= 1e-6)) fail(path, "NIfTI header with a voxel size of 0");
  if (integer(v1 ? 254 : 348, v1 ? 2 : 4) > 0) {  // sform_code: the srow matrix places the voxels
    double m[3][3];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) m[r][c] = number(quatern + (6 + 4 * r + c) * width);
    const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                       m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                       m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if (!(std::abs(det) >= 1e-18)) fail(path, "NIfTI header with a singular voxel-to-world matrix (sform)");
  }
}

// MetaIO frees a pointer it never allocated when a slice file named in the header cannot be
// opened, and reads any value that begins with "LIST" as a list. So the data files are looked
// at first: LOCAL; one file; or "LIST" (or "LIST 2D") followed by one file per line, each of
// which must exist. File-name patterns ("slice%03d.raw 1 93 1") are refused.
void checkMetaImageDataFiles(const std::string& path, const std::string& value, std::istream& rest) {
  const auto corrupt = [&](const std::string& why) { fail(path, "corrupt MetaImage header (" + why + ")"); };
  const auto require = [&](const std::string& name) {
    const std::string file = besideHeader(path, name);
    std::error_code error;
    if (!std::filesystem::is_regular_file(file, error)) corrupt("its data file " + file + " does not exist");
  };
  if (value == "LOCAL") return;
  if (value.empty()) corrupt("ElementDataFile is empty");
  if (value.find('%') != std::string::npos)
    corrupt("ElementDataFile = '" + value + "': file-name patterns are not supported; list the files (LIST)");
  if (value.rfind("LIST", 0) != 0) return require(value);
  if (value != "LIST" && value != "LIST 1D" && value != "LIST 2D" && value != "LIST 3D")
    corrupt("ElementDataFile = '" + value + "' is neither LIST nor a file name");
  int files = 0;
  for (std::string line; std::getline(rest, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    line = trimmed(line);
    if (line.empty()) continue;
    if (++files > 65536) corrupt("more than 65536 files in its LIST");
    require(line);
  }
  if (files == 0) corrupt("ElementDataFile = LIST names no file");
}

// ITK's MetaImage reader (MetaIO) loops without end on some malformed headers (a field without
// '=' before binary bytes, NDims = 3.9e17), so the text header is read here first: every line
// up to ElementDataFile is "Key = Value" in printable text, each key once, NDims an integer
// from 1 to 4 before the per-axis fields, and those hold NDims numbers (NDims^2 for a matrix),
// DimSize positive integers.
void checkMetaImageHeader(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open");
  const auto corrupt = [&](const std::string& why) { fail(path, "corrupt MetaImage header (" + why + ")"); };
  static const std::set<std::string> per_axis = {"DimSize",  "ElementSpacing", "ElementSize",     "Offset",
                                                 "Position", "Origin",         "CenterOfRotation"};
  static const std::set<std::string> matrices = {"TransformMatrix", "Rotation", "Orientation"};
  static const std::set<std::string> scalars = {"HeaderSize", "CompressedDataSize", "ElementNumberOfChannels"};
  std::set<std::string> seen;
  int ndims = 0;
  std::string line;
  for (int n = 1; n <= 256 && std::getline(in, line); ++n) {
    const std::string at = "line " + std::to_string(n);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    for (unsigned char c : line)
      if (c != '\t' && (c < 32 || c > 126)) corrupt("binary bytes in " + at);
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos) corrupt(at + " has no '='");
    const std::string key = trimmed(line.substr(0, eq)), value = trimmed(line.substr(eq + 1));
    if (!seen.insert(key).second) corrupt(key + " given twice");
    if (key == "ElementDataFile") {
      if (ndims == 0) corrupt("no NDims");
      checkMetaImageDataFiles(path, value, in);
      return;
    }
    const bool axes = per_axis.count(key) > 0, matrix = matrices.count(key) > 0, scalar = scalars.count(key) > 0;
    if (key != "NDims" && !axes && !matrix && !scalar) continue;
    std::istringstream values(value);
    std::vector<double> v;
    for (double x; values >> x;) v.push_back(x);
    if (v.empty() || !values.eof()) corrupt(key + " = '" + value + "' is not a list of numbers");
    for (double x : v)
      if (!std::isfinite(x)) corrupt(key + " holds a number that is not finite");
    if (key == "NDims") {
      if (v.size() != 1 || v[0] != std::floor(v[0]) || v[0] < 1 || v[0] > 4) corrupt("NDims = " + value);
      ndims = int(v[0]);
      continue;
    }
    if (scalar) {
      if (v.size() != 1 || v[0] < 0) corrupt(key + " = " + value);
      continue;
    }
    if (ndims == 0) corrupt(key + " before NDims");
    if (v.size() != std::size_t(matrix ? ndims * ndims : ndims))
      corrupt(key + " has " + std::to_string(v.size()) + " numbers for " + std::to_string(ndims) + " dimensions");
    if (key == "DimSize")
      for (double x : v)
        if (x != std::floor(x) || x < 1 || x > 2147483647.0) corrupt("DimSize = " + value);
  }
  corrupt("no ElementDataFile within 256 lines");
}

// GDCM allocates (and zero-fills) a data element's claimed length before reading it: a 40 KB
// file claiming a 2.3 GB element took 2.3 GB. The elements are walked here first, in the
// encoding the file declares (its meta group's transfer syntax), an element without a VR read
// as implicit as GDCM reads it: a claim of more bytes than the file has left is refused.
void checkDicomLengths(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  const std::string b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t n = b.size();
  const auto u16 = [&](std::size_t at, bool big) {
    const unsigned lo = (unsigned char)b[at], hi = (unsigned char)b[at + 1];
    return big ? (lo << 8 | hi) : (hi << 8 | lo);
  };
  const auto u32 = [&](std::size_t at, bool big) {
    return big ? (uint32_t(u16(at, true)) << 16 | u16(at + 2, true))
               : (uint32_t(u16(at + 2, false)) << 16 | u16(at, false));
  };
  static const std::set<std::string> long_vrs = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                                 "SV", "UC", "UN", "UR", "UT", "UV"};
  if (n < 132 || b.compare(128, 4, "DICM") != 0) return;  // no Part 10 header: GDCM decides
  std::size_t at = 132;
  bool explicit_vr = true, big = false, meta = true;
  bool fragments = false;  // inside encapsulated pixel data: items are compressed bytes
  while (at + 8 <= n) {
    const unsigned group = u16(at, big && !meta), element = u16(at + 2, big && !meta);
    if (meta && group != 0x0002) {  // the meta group ends: the data set's own encoding from here
      meta = false;
      continue;
    }
    uint64_t length;
    std::size_t header;
    if (group == 0xfffe) {  // items and delimiters: no VR
      length = u32(at + 4, big && !meta), header = 8;
    } else if (explicit_vr || meta) {
      const std::string vr = b.substr(at + 4, 2);
      if (!std::isupper((unsigned char)vr[0]) || !std::isupper((unsigned char)vr[1])) {
        length = u32(at + 4, big && !meta), header = 8;  // no VR: GDCM reads it as implicit, so here too
      } else if (long_vrs.count(vr)) {
        if (at + 12 > n) return;
        length = u32(at + 8, big && !meta), header = 12;
      } else {
        length = u16(at + 6, big && !meta), header = 8;
      }
    } else {
      length = u32(at + 4, big), header = 8;
    }
    at += header;
    if (group == 0xfffe && element == 0xe0dd) fragments = false;  // a sequence's end
    if (length == 0xffffffffu && meta)  // GDCM asserts on one; the standard requires explicit lengths here
      fail(path, "corrupt DICOM file meta information (an element of group 0002 has an undefined length)");
    if (length == 0xffffffffu) {  // undefined length: its items follow, walked in turn
      if (group == 0x7fe0 && element == 0x0010) fragments = true;
      continue;
    }
    if (group == 0xfffe && element == 0xe000 && length > n - at)
      fail(path, "truncated or corrupt DICOM file (an item claims " + std::to_string(length) + " bytes, " +
                     std::to_string(n - at) + " are left)");
    if (length > n - at) {
      char tag[16];
      std::snprintf(tag, sizeof(tag), "(%04X,%04X)", group, element);
      fail(path, std::string("truncated or corrupt DICOM file (element ") + tag + " claims " + std::to_string(length) +
                     " bytes, " + std::to_string(n - at) + " are left)");
    }
    if (meta && group == 0x0002 && element == 0x0010) {  // Transfer Syntax UID
      std::string ts = b.substr(at, std::size_t(length));
      while (!ts.empty() && (ts.back() == '\0' || ts.back() == ' ')) ts.pop_back();
      if (ts == "1.2.840.10008.1.2.1.99") return;  // deflated: not walked here
      explicit_vr = ts != "1.2.840.10008.1.2";
      big = ts == "1.2.840.10008.1.2.2";
    }
    // An item of a sequence holds elements: walked into, not over; a fragment is skipped.
    if (!(group == 0xfffe && element == 0xe000 && !fragments)) at += std::size_t(length);
  }
}

// Each slice must hold all of its uncompressed pixel data; GDCM reads cut files quietly.
void checkDicomSlice(const std::string& dir, const std::string& file) {
  gdcm::ImageReader reader;
  reader.SetFileName(file.c_str());
  if (!reader.Read()) fail(dir, "corrupt DICOM slice " + file);
  const gdcm::Image& image = reader.GetImage();
  if (!image.GetDataElement().GetByteValue()) return;  // encapsulated (compressed): the codec checks it
  const unsigned* dims = image.GetDimensions();
  const std::uintmax_t needed = std::uintmax_t(dims[0]) * dims[1] * image.GetPixelFormat().GetPixelSize();
  // The pixel data element (7FE0,0010) starts at its tag; its value follows 8 or 12 bytes on.
  std::ifstream in(file, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t at = bytes.rfind(std::string("\xe0\x7f\x10\x00", 4));
  if (at == std::string::npos || bytes.size() < at + 8 + needed) fail(dir, "truncated DICOM slice " + file);
}

// The Series Instance UID (0020,000E) of a slice. ITK's series names (with series details on)
// append the details that split a series (echo, orientation, ...) to it; users know the UID.
std::string seriesUidOf(const std::string& file) {
  gdcm::Reader reader;
  reader.SetFileName(file.c_str());
  std::set<gdcm::Tag> tags{gdcm::Tag(0x0020, 0x000e)};
  if (!reader.ReadSelectedTags(tags)) return {};
  gdcm::StringFilter filter;
  filter.SetFile(reader.GetFile());
  std::string uid = filter.ToString(gdcm::Tag(0x0020, 0x000e));
  while (!uid.empty() && (uid.back() == ' ' || uid.back() == '\0')) uid.pop_back();
  return uid;
}

// The reader a file's extension names, or null for another extension (then ITK's factory
// probes every reader). Probing is avoided where the name says what a file is: a malformed
// .nii handed to GDCM's probe reached an assert in GDCM that aborts (found by fuzz_volume_nifti).
itk::ImageIOBase::Pointer ioForExtension(const std::string& path) {
  std::string lower = path;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  const auto ends = [&](const std::string& e) {
    return lower.size() >= e.size() && lower.compare(lower.size() - e.size(), e.size(), e) == 0;
  };
  if (ends(".nii") || ends(".nii.gz")) return itk::NiftiImageIO::New().GetPointer();
  if (ends(".mha") || ends(".mhd")) return itk::MetaImageIO::New().GetPointer();
  if (ends(".nrrd") || ends(".nhdr")) return itk::NrrdImageIO::New().GetPointer();
  if (ends(".dcm")) return itk::GDCMImageIO::New().GetPointer();
  return nullptr;
}

}  // namespace

PlainVolume readFile(const std::string& path, std::size_t max_voxels) {
  registerReaders();
  checkDicomLengths(path);  // before ITK's probe: GDCMImageIO::CanReadFile parses the whole file
  itk::ImageIOBase::Pointer io = ioForExtension(path);
  if (io && !io->CanReadFile(path.c_str()))
    fail(path, std::string("not a readable volume (corrupt ") + io->GetNameOfClass() + " header)");
  if (!io) io = itk::ImageIOFactory::CreateImageIO(path.c_str(), itk::ImageIOFactory::IOFileModeEnum::ReadMode);
  if (!io) fail(path, "not a readable volume (unsupported format or corrupt header)");
  if (dynamic_cast<itk::NiftiImageIO*>(io.GetPointer())) checkNiftiHeader(path);
  if (dynamic_cast<itk::MetaImageIO*>(io.GetPointer())) checkMetaImageHeader(path);
  io->SetFileName(path);
  try {
    io->ReadImageInformation();
    if (io->GetNumberOfDimensions() < 2 || io->GetNumberOfDimensions() > 3)
      fail(path, "not a 3-D volume (" + std::to_string(io->GetNumberOfDimensions()) + " dimensions)");
    if (io->GetNumberOfComponents() != 1)
      fail(path, "not a scalar volume (" + std::to_string(io->GetNumberOfComponents()) + " components)");
    if (io->GetComponentType() == itk::IOComponentEnum::UNKNOWNCOMPONENTTYPE)
      fail(path, "corrupt header: unknown voxel type");
    std::array<std::size_t, 3> dims{1, 1, 1};
    for (unsigned a = 0; a < io->GetNumberOfDimensions(); ++a) dims[a] = io->GetDimensions(a);
    checkSize(path, dims, max_voxels);
    checkDataPresent(io, path);
  } catch (const itk::ExceptionObject& e) {
    fail(path, "corrupt header: " + itkReason(e));
  }

  auto reader = itk::ImageFileReader<ImageType>::New();
  reader->SetFileName(path);
  reader->SetImageIO(io);
  try {
    reader->Update();
  } catch (const itk::ExceptionObject& e) {
    fail(path, "cannot read the voxels (truncated or corrupt): " + itkReason(e));
  }
  return toPlain(reader->GetOutput(), path + " (" + io->GetNameOfClass() + ")");
}

PlainVolume readDicomSeries(const std::string& dir, const std::string& series_uid, std::size_t max_voxels) {
  registerReaders();
  // GDCM reads every file's header to list the series: each is walked first.
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(dir, error))
    if (entry.is_regular_file(error)) checkDicomLengths(entry.path().string());
  auto names = itk::GDCMSeriesFileNames::New();
  names->SetUseSeriesDetails(true);
  names->SetDirectory(dir);
  // Each series (split further by its details), as its Series Instance UID and slices.
  std::vector<std::pair<std::string, std::vector<std::string>>> series;
  try {
    for (const std::string& name : names->GetSeriesUIDs()) {
      std::vector<std::string> f = names->GetFileNames(name);
      if (!f.empty()) series.emplace_back(seriesUidOf(f.front()), std::move(f));
    }
  } catch (const itk::ExceptionObject& e) {
    fail(dir, "cannot list the DICOM series: " + itkReason(e));
  }
  if (series.empty()) fail(dir, "directory holds no DICOM series");
  std::vector<std::string> files;  // the largest series with the UID asked for, or of all
  for (const auto& [uid, f] : series)
    if ((series_uid.empty() || uid == series_uid) && f.size() > files.size()) files = f;
  if (files.empty()) {
    std::string known;
    for (const auto& [uid, f] : series)
      known += (known.empty() ? "" : ", ") + uid + " (" + std::to_string(f.size()) + " slices)";
    fail(dir, "no DICOM series with UID " + series_uid + "; the directory holds " + known);
  }
  if (files.size() < 2) fail(dir, "DICOM series has a single slice, not a volume");

  auto io = itk::GDCMImageIO::New();
  io->SetFileName(files.front());
  try {
    io->ReadImageInformation();
  } catch (const itk::ExceptionObject& e) {
    fail(dir, "corrupt DICOM slice: " + itkReason(e));
  }
  checkSize(dir, {io->GetDimensions(0), io->GetDimensions(1), files.size()}, max_voxels);
  for (const std::string& f : files) checkDicomSlice(dir, f);

  auto reader = itk::ImageSeriesReader<ImageType>::New();
  reader->SetImageIO(io);
  reader->SetFileNames(files);
  try {
    reader->Update();
  } catch (const itk::ExceptionObject& e) {
    fail(dir, "cannot read the DICOM series (truncated or corrupt slice): " + itkReason(e));
  }
  // Geometry only: the reader's meta-data dictionaries (patient name, ID, ...) are dropped.
  std::string which = std::to_string(files.size()) + " slices";
  if (!series_uid.empty())
    which = series_uid + ", " + which;
  else if (series.size() > 1)
    which += ", the largest of " + std::to_string(series.size()) + " series";
  return toPlain(reader->GetOutput(), dir + " (DICOM series, " + which + ")");
}

}  // namespace marvis_render::itk_reader
