// marvis_volume_reader: the child process of an isolated readVolume (volume_io.hpp). It
// parses one volume file or DICOM directory in this process, where a crash or a hang in ITK,
// GDCM or MetaIO harms nothing but itself, and writes the volume, or the error that refused
// it, to the file descriptor it is given (volume_stream.hpp).
//   marvis_volume_reader --fd N [--max-voxels N] [--series-uid UID] -- PATH
#include "marvis_render/volume_io.hpp"
#include "../lib/volume_stream.hpp"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

int main(int argc, char** argv) {
  int fd = -1;
  std::string path;
  marvis_render::VolumeReadOptions options;
  options.isolated = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool value = i + 1 < argc;
    if (arg == "--fd" && value) {
      fd = std::atoi(argv[++i]);
    } else if (arg == "--max-voxels" && value) {
      options.max_voxels = std::strtoull(argv[++i], nullptr, 10);
    } else if (arg == "--series-uid" && value) {
      options.series_uid = argv[++i];
    } else if (arg == "--" && value) {
      path = argv[++i];
    } else {
      std::fprintf(stderr, "usage: marvis_volume_reader --fd N [--max-voxels N] [--series-uid UID] -- PATH\n");
      return 2;
    }
  }
  if (fd < 0 || path.empty()) {
    std::fprintf(stderr, "marvis_volume_reader: --fd and a path are needed\n");
    return 2;
  }
  try {
    const marvis_render::Volume volume = marvis_render::readVolume(path, options);
    return marvis_render::volume_stream::writeVolume(fd, volume) ? 0 : 1;
  } catch (const marvis_render::VolumeReadError& e) {
    return marvis_render::volume_stream::writeError(fd, e.what()) ? 0 : 1;
  } catch (const std::exception& e) {
    return marvis_render::volume_stream::writeError(fd, path + ": cannot be read (" + e.what() + ")") ? 0 : 1;
  }
}
