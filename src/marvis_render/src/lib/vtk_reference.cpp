#include "marvis_render/vtk_reference.hpp"

#include <opencv2/imgproc.hpp>

#include <vtkCamera.h>
#include <vtkColorTransferFunction.h>
#include <vtkFixedPointVolumeRayCastMapper.h>
#include <vtkFloatArray.h>
#include <vtkImageData.h>
#include <vtkMatrix4x4.h>
#include <vtkNew.h>
#include <vtkPiecewiseFunction.h>
#include <vtkPointData.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkUnsignedCharArray.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>

#include <chrono>
#include <cmath>
#include <cstring>

namespace marvis_render {

VtkReferenceResult renderWithVtk(const Volume& volume, const TransferFunction& tf, const PinholeCamera& camera,
                                 const Eigen::Isometry3d& camera_from_volume, double step_mm, bool shaded,
                                 const Material& material, const cv::Vec3b& background, int frames) {
  vtkNew<vtkImageData> image;
  image->SetDimensions(volume.size.x(), volume.size.y(), volume.size.z());
  image->SetSpacing(volume.spacing.x(), volume.spacing.y(), volume.spacing.z());
  image->SetOrigin(0, 0, 0);
  vtkNew<vtkFloatArray> scalars;
  scalars->SetNumberOfTuples(vtkIdType(volume.voxelCount()));
  std::memcpy(scalars->GetPointer(0), volume.data.data(), volume.voxelCount() * sizeof(float));
  image->GetPointData()->SetScalars(scalars);

  vtkNew<vtkColorTransferFunction> colour;
  vtkNew<vtkPiecewiseFunction> opacity;
  for (const TfPoint& p : tf.points) {
    colour->AddRGBPoint(p.value, p.rgb.x(), p.rgb.y(), p.rgb.z());
    opacity->AddPoint(p.value, p.opacity);
  }
  vtkNew<vtkVolumeProperty> property;
  property->SetColor(colour);
  property->SetScalarOpacity(opacity);
  property->SetScalarOpacityUnitDistance(tf.unit_distance_mm);
  property->SetInterpolationTypeToLinear();
  property->SetShade(shaded ? 1 : 0);
  property->SetAmbient(material.ambient);
  property->SetDiffuse(material.diffuse);
  property->SetSpecular(material.specular);
  property->SetSpecularPower(material.shininess);

  vtkNew<vtkFixedPointVolumeRayCastMapper> mapper;
  mapper->SetInputData(image);
  mapper->AutoAdjustSampleDistancesOff();
  mapper->SetSampleDistance(float(step_mm));
  mapper->SetImageSampleDistance(1.0);

  // VTK's world is the camera frame in mm; the image data's points (spacing * index) are
  // placed by the volume's physical placement and the pose.
  Eigen::Affine3d placement = Eigen::Affine3d::Identity();
  placement.linear() = volume.direction;
  placement.translation() = volume.origin;
  Eigen::Affine3d camera_mm = Eigen::Affine3d::Identity();
  camera_mm.linear() = camera_from_volume.linear();
  camera_mm.translation() = camera_from_volume.translation() * 1000.0;
  const Eigen::Matrix4d m = (camera_mm * placement).matrix();
  vtkNew<vtkMatrix4x4> user;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) user->SetElement(r, c, m(r, c));
  vtkNew<vtkVolume> actor;
  actor->SetMapper(mapper);
  actor->SetProperty(property);
  actor->SetUserMatrix(user);

  vtkNew<vtkRenderer> renderer;
  renderer->AddVolume(actor);
  renderer->SetBackground(background[0] / 255.0, background[1] / 255.0, background[2] / 255.0);
  vtkCamera* cam = renderer->GetActiveCamera();
  cam->SetPosition(0, 0, 0);
  cam->SetFocalPoint(0, 0, 1);
  cam->SetViewUp(0, -1, 0);
  cam->SetViewAngle(2 * std::atan(camera.height / (2 * camera.fy)) * 180 / M_PI);
  // Principal point offset from the centre, in VTK's normalised window coordinates.
  cam->SetWindowCenter(-(camera.cx - (camera.width - 1) / 2.0) * 2 / camera.width,
                       (camera.cy - (camera.height - 1) / 2.0) * 2 / camera.height);
  cam->SetClippingRange(10, 10000);
  renderer->LightFollowCameraOn();

  vtkNew<vtkRenderWindow> window;
  window->SetOffScreenRendering(1);
  window->SetSize(camera.width, camera.height);
  window->AddRenderer(renderer);
  window->Render();  // warm-up: builds the mapper's internal 16-bit copy and gradients
  VtkReferenceResult out;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < std::max(1, frames); ++i) {
    actor->Modified();
    window->Render();
  }
  out.ms_per_frame =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() / std::max(1, frames);

  vtkNew<vtkUnsignedCharArray> pixels;
  window->GetPixelData(0, 0, camera.width - 1, camera.height - 1, 1, pixels);
  out.rgb.create(camera.height, camera.width, CV_8UC3);
  for (int v = 0; v < camera.height; ++v)  // VTK's rows run bottom to top
    std::memcpy(out.rgb.ptr(camera.height - 1 - v), pixels->GetPointer(std::size_t(v) * camera.width * 3),
                std::size_t(camera.width) * 3);
  return out;
}

double ssim(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat ga, gb;
  cv::cvtColor(a, ga, cv::COLOR_RGB2GRAY);
  cv::cvtColor(b, gb, cv::COLOR_RGB2GRAY);
  ga.convertTo(ga, CV_64F);
  gb.convertTo(gb, CV_64F);
  const double c1 = std::pow(0.01 * 255, 2), c2 = std::pow(0.03 * 255, 2);
  auto blur = [](const cv::Mat& m) {
    cv::Mat r;
    cv::GaussianBlur(m, r, cv::Size(11, 11), 1.5);
    return r;
  };
  const cv::Mat mu_a = blur(ga), mu_b = blur(gb);
  const cv::Mat aa = blur(ga.mul(ga)) - mu_a.mul(mu_a), bb = blur(gb.mul(gb)) - mu_b.mul(mu_b);
  const cv::Mat ab = blur(ga.mul(gb)) - mu_a.mul(mu_b);
  cv::Mat num = (2 * mu_a.mul(mu_b) + c1).mul(2 * ab + c2);
  cv::Mat den = (mu_a.mul(mu_a) + mu_b.mul(mu_b) + c1).mul(aa + bb + c2);
  cv::Mat map;
  cv::divide(num, den, map);
  return cv::mean(map)[0];
}

}  // namespace marvis_render
