// The reference the issue compares against: VTK's CPU ray caster
// (vtkFixedPointVolumeRayCastMapper, what 3D Slicer users get without a GPU) with the same
// volume, camera, transfer function, sample distance and shading, rendered off-screen (VTK
// needs an X display even for its CPU mapper: run under xvfb-run). VTK stays in one .cpp.
#pragma once

#include "marvis_render/ray_caster.hpp"

namespace marvis_render {

struct VtkReferenceResult {
  cv::Mat rgb;              // CV_8UC3, top row first, over `background`
  double ms_per_frame = 0;  // mean over `frames` renders after one warm-up render
};

VtkReferenceResult renderWithVtk(const Volume& volume, const TransferFunction& absolute_tf, const PinholeCamera& camera,
                                 const Eigen::Isometry3d& camera_from_volume, double step_mm, bool shaded,
                                 const Material& material, const cv::Vec3b& background, int frames = 1);

// Mean structural similarity of the grey levels (Wang et al. 2004: 11x11 Gaussian window,
// sigma 1.5, K1 = 0.01, K2 = 0.03, L = 255) of two CV_8UC3 images of one size.
double ssim(const cv::Mat& a, const cv::Mat& b);

}  // namespace marvis_render
