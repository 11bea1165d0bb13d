// Saving a file so that the previous one survives any failure (disk full, no permission, a
// crash mid-write): the content goes to `<path>.tmp`, is flushed and checked, and only then
// renamed over `path` (rename is atomic within a file system). Plain C++, for the libraries'
// savers (the tracker's model, the registration file).
#pragma once

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <stdexcept>
#include <string>

namespace marvis_msgs {

// `write` fills the stream; a failure anywhere throws std::runtime_error naming `what` and the
// file, and leaves `path` as it was.
inline void writeFileAtomically(const std::string& path, const std::string& what,
                                const std::function<void(std::ostream&)>& write) {
  const std::string tmp = path + ".tmp";
  // A folder named for the first time (model_out:=/new/folder/model) is made, as a user expects.
  const std::filesystem::path folder = std::filesystem::path(path).parent_path();
  std::error_code ignored;  // a folder that cannot be made shows as the write's error below
  if (!folder.empty()) std::filesystem::create_directories(folder, ignored);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out)
      throw std::runtime_error("cannot write " + what + " " + tmp + " (no permission, or no such folder?); " + path +
                               " is unchanged");
    write(out);
    out.flush();
    if (!out) {
      out.close();
      std::remove(tmp.c_str());
      throw std::runtime_error("failed writing " + what + " " + tmp + " (disk full?); " + path + " is unchanged");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot replace " + what + " " + path + " by " + tmp + "; " + path + " is unchanged");
  }
}

}  // namespace marvis_msgs
