// Our DVR against VTK's CPU ray caster (vtkFixedPointVolumeRayCastMapper) on the CT head,
// same camera, transfer function, sample distance and mode: SSIM >= 0.95. VTK needs an X
// display even off-screen: without DISPLAY the test starts its own Xvfb (virtual_display.hpp),
// and every test fails with the reason when there is none.
#include "marvis_render/render_setup.hpp"
#include "marvis_render/volume_io.hpp"
#include "marvis_render/vtk_reference.hpp"
#include "virtual_display.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <memory>

using namespace marvis_render;

namespace {

std::unique_ptr<marvis_test::VirtualDisplay> g_display;  // made in main, before any test

class VtkComparison : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(g_display && g_display->ok()) << g_display->error(); }
};

cv::Mat ours(RayCaster& caster, const PinholeCamera& cam, const Eigen::Isometry3d& pose, const RenderOptions& o) {
  RenderResult r;
  caster.render(cam, pose, o, r);
  cv::Mat black(cam.height, cam.width, CV_8UC3, cv::Scalar(0, 0, 0)), out;
  blendOver(r.rgba, black, out);
  return out;
}

void expectSimilar(const std::string& volume_file, double value_offset, const std::string& preset, const HeadView& view,
                   double step_mm, double min_ssim) {
  Volume v = readVolume(std::string(MARVIS_SHARED_DATA) + "/volumes/" + volume_file);
  for (float& x : v.data) x += float(value_offset);
  const TransferFunction tf = readTransferFunction(presetFile(MARVIS_RENDER_PRESETS, preset));
  RayCaster caster(v);
  caster.setTransferFunction(tf);
  const PinholeCamera cam{640, 480, 525, 525, 319.5, 239.5};
  const Eigen::Isometry3d pose = cameraFromVolume(v, view);
  RenderOptions o;
  o.step_mm = step_mm;
  const cv::Mat mine = ours(caster, cam, pose, o);
  const VtkReferenceResult vtk = renderWithVtk(v, tf.absolute(caster.minValue(), caster.maxValue()), cam, pose, step_mm,
                                               false, Material(), cv::Vec3b(0, 0, 0));
  const double s = ssim(mine, vtk.rgb);
  std::printf("%s, %s, step %.2f mm: SSIM %.4f against vtkFixedPointVolumeRayCastMapper\n", volume_file.c_str(),
              preset.c_str(), step_mm, s);
  EXPECT_GE(s, min_ssim);
  // Not trivially similar: the head covers a good part of the image in both.
  cv::Mat grey;
  cv::cvtColor(vtk.rgb, grey, cv::COLOR_RGB2GRAY);
  EXPECT_GT(cv::countNonZero(grey > 20), 20000);
  cv::Mat bgr;
  cv::cvtColor(vtk.rgb, bgr, cv::COLOR_RGB2BGR);
  cv::imwrite(::testing::TempDir() + "vtk_" + preset + ".png", bgr);
  cv::cvtColor(mine, bgr, cv::COLOR_RGB2BGR);
  cv::imwrite(::testing::TempDir() + "ours_" + preset + ".png", bgr);
}

}  // namespace

TEST_F(VtkComparison, CtHeadDvrMatchesVtkFixedPointRayCaster) {
  HeadView view;
  view.superior = Eigen::Vector3d(0, 0, -1);  // headsq: the crown lies toward low z
  view.distance_m = 0.45;
  expectSimilar("headsq_64x64x93_u16le.mhd", -1000, "ct_skin", view, 0.5, 0.95);
  view.yaw_deg = 40;
  expectSimilar("headsq_64x64x93_u16le.mhd", -1000, "ct_bone", view, 0.5, 0.95);
}

TEST_F(VtkComparison, MriHeadDvrMatchesVtkFixedPointRayCaster) {
  HeadView view;
  view.distance_m = 0.45;
  expectSimilar("chris_t1.nii.gz", 0, "mr_skin", view, 0.5, 0.95);
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  g_display = std::make_unique<marvis_test::VirtualDisplay>();
  if (!g_display->ok()) std::fprintf(stderr, "test_vtk_comparison: %s\n", g_display->error().c_str());
  const int result = RUN_ALL_TESTS();
  g_display.reset();  // stops the X server it started
  return result;
}
