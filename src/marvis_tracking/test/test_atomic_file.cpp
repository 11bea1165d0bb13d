// Saved files survive a failed save (marvis_msgs/atomic_file.h, used by the tracker's model
// and the registration file): a write error (as a full disk gives) or a temporary file that
// cannot be made leaves the previous file as it was, and no temporary behind.
#include "marvis_msgs/atomic_file.h"

#include <gtest/gtest.h>

#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <iterator>

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

bool exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

}  // namespace

TEST(AtomicFile, WritesAndReplaces) {
  const std::string path = ::testing::TempDir() + "marvis_atomic_a.bin";
  marvis_msgs::writeFileAtomically(path, "test file", [](std::ostream& out) { out << "first"; });
  EXPECT_EQ(slurp(path), "first");
  marvis_msgs::writeFileAtomically(path, "test file", [](std::ostream& out) { out << "second"; });
  EXPECT_EQ(slurp(path), "second");
  EXPECT_FALSE(exists(path + ".tmp"));
  std::remove(path.c_str());
}

TEST(AtomicFile, AWriteErrorLeavesThePreviousFile) {
  const std::string path = ::testing::TempDir() + "marvis_atomic_b.bin";
  marvis_msgs::writeFileAtomically(path, "test file", [](std::ostream& out) { out << "good model"; });
  try {
    marvis_msgs::writeFileAtomically(path, "test file", [](std::ostream& out) {
      out << "half a mod";
      out.setstate(std::ios::badbit);  // what a full disk does to the stream
    });
    ADD_FAILURE() << "no error for a failed write";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("disk full"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path + " is unchanged"), std::string::npos) << e.what();
  }
  EXPECT_EQ(slurp(path), "good model");
  EXPECT_FALSE(exists(path + ".tmp"));
  std::remove(path.c_str());
}

TEST(AtomicFile, NoTemporaryFileLeavesThePreviousFile) {
  const std::string path = ::testing::TempDir() + "marvis_atomic_c.bin";
  marvis_msgs::writeFileAtomically(path, "test file", [](std::ostream& out) { out << "good model"; });
  ::mkdir((path + ".tmp").c_str(), 0755);  // in the way of the temporary file
  EXPECT_THROW(marvis_msgs::writeFileAtomically(path, "test file", [](std::ostream& out) { out << "new"; }),
               std::runtime_error);
  EXPECT_EQ(slurp(path), "good model");
  ::rmdir((path + ".tmp").c_str());
  std::remove(path.c_str());
}

// A model saved into a folder not made yet (model_out:=/new/folder/model): the folder is made.
// A fresh machine's first run had saved nothing this way.
TEST(AtomicFile, MakesAFolderNamedForTheFirstTime) {
  const std::string folder = ::testing::TempDir() + "marvis_atomic_new/a/b";
  std::filesystem::remove_all(::testing::TempDir() + "marvis_atomic_new");
  const std::string path = folder + "/model.tsdf";
  marvis_msgs::writeFileAtomically(path, "test file", [](std::ostream& out) { out << "model"; });
  EXPECT_EQ(slurp(path), "model");
  std::filesystem::remove_all(::testing::TempDir() + "marvis_atomic_new");
}
