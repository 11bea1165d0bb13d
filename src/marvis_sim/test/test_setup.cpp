// The project's set-up installs every program that its tests, benchmarks, demo and tools run
// (tools/required-programs.txt): each is on PATH, and its Debian package is one that
// tools/install_deps.sh installs (tools/debian-packages.txt). A missing program fails here
// by name instead of as a test that cannot start.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

struct Program {
  std::string name, package, used_by;
};

std::vector<Program> requiredPrograms() {
  std::ifstream in(std::string(MARVIS_ROOT) + "/tools/required-programs.txt");
  std::vector<Program> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    Program p;
    fields >> p.name >> p.package >> std::ws;
    std::getline(fields, p.used_by);
    if (!p.name.empty()) out.push_back(p);
  }
  return out;
}

std::set<std::string> installedByTheProject() {
  std::ifstream in(std::string(MARVIS_ROOT) + "/tools/debian-packages.txt");
  std::set<std::string> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream words(line);
    for (std::string w; words >> w;) out.insert(w);
  }
  return out;
}

bool onPath(const std::string& program) {
  const char* env = std::getenv("PATH");
  std::stringstream dirs(std::string(env ? env : "") + ":/usr/bin:/bin:/usr/sbin:/sbin");
  for (std::string dir; std::getline(dirs, dir, ':');) {
    if (dir.empty()) continue;
    const std::string candidate = dir + "/" + program;
    struct stat st;
    if (stat(candidate.c_str(), &st) == 0 && S_ISREG(st.st_mode) && access(candidate.c_str(), X_OK) == 0) return true;
  }
  return false;
}

TEST(Setup, ListsTheProgramsItRuns) {
  const auto programs = requiredPrograms();
  ASSERT_GE(programs.size(), 10u) << "tools/required-programs.txt is missing or empty";
  std::set<std::string> names;
  for (const Program& p : programs) names.insert(p.name);
  for (const char* name : {"xvfb-run", "Xvfb", "xauth", "debootstrap", "rostest", "roslaunch"})
    EXPECT_TRUE(names.count(name)) << name << " is run by the project but not in tools/required-programs.txt";
}

TEST(Setup, EveryProgramItRunsIsInstalled) {
  for (const Program& p : requiredPrograms())
    EXPECT_TRUE(onPath(p.name)) << "program '" << p.name << "' (used by " << p.used_by
                                << ") is not on PATH: install Debian package " << p.package
                                << " (tools/install_deps.sh)";
}

TEST(Setup, EveryProgramsPackageIsInstalledByTheSetUp) {
  const auto packages = installedByTheProject();
  ASSERT_FALSE(packages.empty()) << "tools/debian-packages.txt is missing or empty";
  for (const Program& p : requiredPrograms())
    EXPECT_TRUE(packages.count(p.package)) << "program '" << p.name << "' comes from Debian package " << p.package
                                           << ", which tools/debian-packages.txt does not list";
}

}  // namespace
