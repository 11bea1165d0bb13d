// Lighting from the patient's own face when there is no light probe (issue 17, item 2): the
// colour image of the face and the reference model's normals at the tracked pose, fitted with
// a Lambertian model, value = exposure * albedo / pi * E(n), where the irradiance E is the
// 9-coefficient SH radiance convolved with the cosine lobe (A_0 = pi, A_1 = 2 pi / 3,
// A_2 = pi / 4). Least squares, reweighted (Tukey) against what is not Lambertian skin:
// specular highlights, hair, eyebrows, the background at the silhouette.
//
// What a face cannot tell: the scale of the light apart from the skin's albedo and the
// camera's exposure (both given: a skin-reflectance prior and the driver's exposure, or 1 for
// image units), its colour apart from the skin's, and light from behind the head (the normals
// seen face the camera; the fit keeps band 2 small with a ridge).
#pragma once

#include "marvis_lighting/spherical_harmonics.hpp"

#include <opencv2/core.hpp>

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

namespace marvis_lighting {

struct FaceLightingParams {
  double gamma = 2.2;                        // the colour image's encoding
  Eigen::Vector3d albedo{0.45, 0.30, 0.24};  // skin reflectance prior, linear RGB
  double exposure = 1.0;                     // linear value = exposure x radiance
  int stride = 2;                            // every n-th pixel in x and y
  double min_facing = 0.25;                  // cos of the angle between normal and view ray
  int min_value = 6, max_value = 245;        // 8-bit: too dark or clipped pixels are left out
  int min_samples = 200;
  int iterations = 6;  // reweighting rounds
  // Tikhonov weights, relative to the normal matrix' mean diagonal. Over normals that face the
  // camera, band 2 (z^2, xz, ...) and bands 0-1 (1, z, ...) are nearly collinear: fitted
  // freely, band 2 soaks up the light and turns band 1 (the dominant direction) by 100 deg on
  // a recorded face. Band 2 is held small.
  double ridge = 1e-6, band2_ridge = 0.1;
};

// One face pixel: its unit normal and unit view ray (camera optical frame) and its linear RGB.
struct FaceSample {
  Eigen::Vector3f normal, ray, rgb;
};

struct FaceLightingFit {
  int samples = 0;  // used in the fit
  int inliers = 0;  // with a final weight above one half
  double rms = 0;   // of the inliers' grey residual, in value / albedo
};

// Unit normals (CV_32FC3, camera frame, facing the camera) of a depth image (metres, CV_32FC1,
// 0 = none) from the cross product of its neighbours' back-projections; (0, 0, 0) where a
// neighbour is missing or the surface jumps (more than `max_step` metres).
cv::Mat normalsFromDepth(const cv::Mat& depth_m, double fx, double fy, double cx, double cy, double max_step = 0.01);

// The face's samples: pixels of `mask` (CV_8UC1, non-zero = face; empty = wherever the normals
// are set) with a normal facing the camera and a value neither clipped nor black. rgb8 and
// normals must be the same size.
std::vector<FaceSample> faceSamples(const cv::Mat& rgb8, const cv::Mat& normals, const cv::Mat& mask, double fx,
                                    double fy, double cx, double cy, const FaceLightingParams& params);

// The 9 x RGB radiance SH (camera frame) the samples were lit by; nothing, with `why`, when
// there are too few samples or the fit is degenerate.
std::optional<ShCoefficients> estimateShFromFace(const std::vector<FaceSample>& samples,
                                                 const FaceLightingParams& params, std::string& why,
                                                 FaceLightingFit* fit = nullptr);

}  // namespace marvis_lighting
