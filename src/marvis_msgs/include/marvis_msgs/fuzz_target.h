// Fuzz targets for every input a user or a device hands MARVIS (issue 16): one source per
// input, `MARVIS_FUZZ_TARGET { ... data, size ... }`, built two ways by
// marvis_add_fuzz_target() (cmake/marvis_fuzz.cmake):
//  - by `make fuzz` (tools/fuzz.sh: clang, libFuzzer, ASan + UBSan) as libFuzzer's
//    LLVMFuzzerTestOneInput;
//  - by `make test` as a GoogleTest that runs the target on every file of its corpus (the
//    committed seeds and regressions, test/fuzz/corpus/<target>/) and on its seeds from the
//    shared data, so that every crash once found stays fixed.
// A target returns 0; an input it rejects must be rejected by an exception of the kinds the
// nodes catch (std::exception), never by a crash, a hang or an unbounded allocation. A target
// checks what its reader promises (finite values, sizes within bounds) with MARVIS_FUZZ_CHECK,
// which aborts: libFuzzer then saves the input as a crash.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

namespace marvis::fuzz {

// The input as a file with the given extension (readers that take a path and probe the
// format by name), removed again when it goes out of scope.
class InputFile {
 public:
  InputFile(const uint8_t* data, std::size_t size, const std::string& extension) {
    const char* tmp = std::getenv("TMPDIR");
    std::string pattern = std::string(tmp && *tmp ? tmp : "/tmp") + "/marvis_fuzz_XXXXXX" + extension;
    const int fd = mkstemps(pattern.data(), int(extension.size()));
    if (fd < 0) std::abort();  // no temporary directory: nothing can be fuzzed
    for (std::size_t done = 0; done < size;) {
      const ssize_t n = write(fd, data + done, size - done);
      if (n <= 0) std::abort();
      done += std::size_t(n);
    }
    close(fd);
    path_ = pattern;
  }
  ~InputFile() { std::remove(path_.c_str()); }
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

inline std::string asText(const uint8_t* data, std::size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

// Message fields taken from the input one after another (zeros once it runs out), so that a
// target builds a message field by field as a publisher could fill it, with a data array of
// any length independent of the sizes the message claims.
class ByteReader {
 public:
  ByteReader(const uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  template <class T>
  T take() {
    T value{};
    const std::size_t n = std::min(sizeof(T), size_);
    std::memcpy(&value, data_, n);
    data_ += n, size_ -= n;
    return value;
  }
  std::string takeString(std::size_t max_length) {
    std::string s(std::min<std::size_t>(take<uint8_t>() % (max_length + 1), size_), '\0');
    std::memcpy(s.data(), data_, s.size());
    data_ += s.size(), size_ -= s.size();
    return s;
  }
  std::vector<uint8_t> rest() {
    std::vector<uint8_t> r(data_, data_ + size_);
    data_ += size_, size_ = 0;
    return r;
  }

 private:
  const uint8_t* data_;
  std::size_t size_;
};

}  // namespace marvis::fuzz

#define MARVIS_FUZZ_CHECK(condition, what)                                               \
  do {                                                                                   \
    if (!(condition)) {                                                                  \
      std::fprintf(stderr, "fuzz check failed: %s (%s:%d)\n", what, __FILE__, __LINE__); \
      std::abort();                                                                      \
    }                                                                                    \
  } while (0)

#ifdef MARVIS_FUZZ_REPLAY
// The regression test: every file of the corpus directory and every seed, through the target.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <iterator>
#include <sstream>
#include <vector>

static int marvisFuzzTarget(const uint8_t* data, std::size_t size);

namespace marvis::fuzz {
inline std::vector<std::filesystem::path> replayInputs() {
  namespace fs = std::filesystem;
  std::vector<fs::path> inputs;
  std::stringstream seeds(MARVIS_FUZZ_INPUTS);  // '|'-separated files and directories
  for (std::string item; std::getline(seeds, item, '|');) {
    if (item.empty() || !fs::exists(item)) continue;
    if (fs::is_directory(item)) {
      for (const auto& entry : fs::recursive_directory_iterator(item))
        if (entry.is_regular_file()) inputs.push_back(entry.path());
    } else {
      inputs.push_back(item);
    }
  }
  std::sort(inputs.begin(), inputs.end());
  return inputs;
}
}  // namespace marvis::fuzz

TEST(FuzzRegression, EveryCorpusInputIsHandled) {
  const auto inputs = marvis::fuzz::replayInputs();
  ASSERT_FALSE(inputs.empty()) << "no corpus in " << MARVIS_FUZZ_INPUTS;
  for (const auto& path : inputs) {
    SCOPED_TRACE(path.string());
    std::ifstream in(path, std::ios::binary);
    const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(0, marvisFuzzTarget(bytes.data(), bytes.size()));
  }
  std::printf("replayed %zu inputs\n", inputs.size());
}

#define MARVIS_FUZZ_TARGET static int marvisFuzzTarget(const uint8_t* data, std::size_t size)
#else
#define MARVIS_FUZZ_TARGET extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size)
#endif
