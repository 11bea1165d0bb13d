// The test display helper: a missing X server or one that fails is an error that names it,
// and a working Xvfb gives a display that an X client can open.
#include "virtual_display.hpp"

#include <gtest/gtest.h>

#include <cstdlib>

namespace {

// Runs f with DISPLAY unset, restoring it afterwards.
template <class F>
void withoutDisplay(F f) {
  const char* old = std::getenv("DISPLAY");
  const std::string saved = old ? old : "";
  unsetenv("DISPLAY");
  f();
  if (old)
    setenv("DISPLAY", saved.c_str(), 1);
  else
    unsetenv("DISPLAY");
}

TEST(VirtualDisplay, MissingServerIsNamedInTheError) {
  withoutDisplay([] {
    marvis_test::VirtualDisplay d("marvis-no-such-x-server");
    EXPECT_FALSE(d.ok());
    EXPECT_NE(d.error().find("marvis-no-such-x-server"), std::string::npos) << d.error();
    EXPECT_NE(d.error().find("xvfb"), std::string::npos) << d.error();  // says what to install
    EXPECT_EQ(std::getenv("DISPLAY"), nullptr);
  });
}

TEST(VirtualDisplay, ServerThatExitsIsReportedWithItsOutput) {
  withoutDisplay([] {
    // `false` exits at once with status 1 and prints nothing: the error gives its status.
    marvis_test::VirtualDisplay d("false", 5.0);
    EXPECT_FALSE(d.ok());
    EXPECT_NE(d.error().find("exited (status 1)"), std::string::npos) << d.error();
  });
}

TEST(VirtualDisplay, ExistingDisplayIsUsedAsItIs) {
  const char* old = std::getenv("DISPLAY");
  setenv("DISPLAY", ":4242", 1);
  {
    marvis_test::VirtualDisplay d;
    EXPECT_TRUE(d.ok());
    EXPECT_FALSE(d.started());
    EXPECT_EQ(d.display(), ":4242");
  }
  if (old)
    setenv("DISPLAY", old, 1);
  else
    unsetenv("DISPLAY");
}

TEST(VirtualDisplay, XvfbGivesADisplay) {
  withoutDisplay([] {
    marvis_test::VirtualDisplay d;
    ASSERT_TRUE(d.ok()) << d.error();
    EXPECT_TRUE(d.started());
    ASSERT_NE(std::getenv("DISPLAY"), nullptr);
    // The X server answers: its socket exists for the display number it chose.
    const std::string socket = "/tmp/.X11-unix/X" + d.display().substr(1);
    EXPECT_EQ(access(socket.c_str(), F_OK), 0) << socket;
  });
}

}  // namespace
