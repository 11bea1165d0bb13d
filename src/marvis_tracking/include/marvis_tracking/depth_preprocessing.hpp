// Depth pre-processing of every frame (the dissertation's section 3.1): millimetres to metres, the
// bilateral filter of Eq. 3.2-3.3, the background Z cut, vertex maps, normal maps from the
// eigenvector of the smallest eigenvalue of each vertex's local covariance, and image
// pyramids for coarse-to-fine ICP. Depth maps are CV_32FC1 metres, 0 = no measurement;
// vertex and normal maps are CV_32FC3 with NaN where undefined. Loops are plain per-pixel
// kernels over raw rows so that a CUDA back end can reuse them.
#pragma once

#include "marvis_msgs/pinhole_camera.h"

#include <opencv2/core.hpp>

#include <vector>

namespace marvis_tracking {

// The depth camera, in the per-pixel kernels' precision: the one camera model
// (marvis_msgs/pinhole_camera.h) in float.
using marvis::PinholeCameraf;

struct BilateralParams {
  int radius = 3;         // window (2 radius + 1)^2: 7x7 as in the seed (m = n = 3)
  float sigma_d = 4.5f;   // spatial sigma, pixels
  float sigma_c = 0.03f;  // range sigma, metres (30 mm)
  bool disk = false;      // only offsets within `radius` of the centre (OpenCV's window)
};

// CV_16UC1 millimetres -> CV_32FC1 metres; 0 stays 0. Throws std::invalid_argument otherwise.
cv::Mat depthToMetres(const cv::Mat& depth_mm);

// Edge-preserving smoothing; invalid pixels neither contribute nor get a value.
cv::Mat bilateralFilterDepth(const cv::Mat& depth_m, const BilateralParams& params = {});

// Sets depth beyond z_max (metres) to 0: the background cut (default 1.3 m in the seed).
void cutBeyond(cv::Mat& depth_m, float z_max);

// The depth less every pixel within radius_px (a square, at most 254) of an edge, into `out`.
// Edges are the pixels without depth and those with a neighbour (3 x 3) more than jump_m
// nearer or farther than themselves. A structured-light sensor widens silhouettes (its
// correlation window, its lateral noise): the pixels just beyond an edge report the edge's
// depth. Fused, they inflate a model wherever it is seen edge-on. Pixels beyond the image's
// border are no edge; radius_px 0 takes off the jumps' own pixels alone. NaN and negative
// depth become 0.
void eraseAtEdges(const cv::Mat& depth_m, int radius_px, float jump_m, cv::Mat& out);

// The smallest rectangle holding every pixel with depth (> 0) of a CV_32FC1 map; empty when
// none has. Faster than cv::boundingRect(depth > 0): no mask, and rows without depth are
// passed in SIMD lanes.
cv::Rect depthBounds(const cv::Mat& depth_m);

// V(u, v) = D(u, v) K^-1 [u v 1]^T.
cv::Mat vertexMap(const cv::Mat& depth_m, const PinholeCameraf& K);
void vertexMap(const cv::Mat& depth_m, const PinholeCameraf& K, cv::Mat& out);  // into out's memory if it fits

// Unit normals facing the camera, from the covariance of the valid vertices within
// `radius` pixels and `max_distance` metres of each vertex (at least 5 of them).
cv::Mat normalMap(const cv::Mat& vertices, int radius = 2, float max_distance = 0.02f);
void normalMap(const cv::Mat& vertices, cv::Mat& out, int radius = 2, float max_distance = 0.02f);

// The unit eigenvector of the smallest eigenvalue of a symmetric positive semi-definite 3x3
// matrix c = {xx, xy, xz, yy, yz, zz} whose other two eigenvalues are well above it (a surface
// patch's covariance), to 1e-4 rad; false when the two smallest are both ~0 (collinear points).
// The adjugate raised to the 16th power: a fraction of a closed-form solver's time (its cubic's trig).
bool smallestEigenvector(const float c[6], float n[3]);

// Level 0 is the input; each next level halves the size, averaging the 2x2 block's pixels
// that lie within 3 sigma_c of the block's first valid pixel (no blur across edges).
std::vector<cv::Mat> depthPyramid(const cv::Mat& depth_m, int levels, float sigma_c = 0.03f);

}  // namespace marvis_tracking
