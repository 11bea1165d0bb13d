// Mesh export of the reference model: marching cubes over the allocated TSDF blocks, and a
// binary PLY writer/reader. The 256-case triangle table is derived at start-up from the
// cube's topology (edges around each face, ambiguous faces split so that the inside
// corners stay apart) instead of being typed in, so that neighbouring cubes always agree on
// a shared face and the mesh is watertight.
#pragma once

#include "marvis_tracking/tsdf_volume.hpp"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace marvis_tracking {

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;   // model frame, metres
  std::vector<Eigen::Vector3f> normals;    // outward unit normals
  std::vector<Eigen::Vector3i> triangles;  // counter-clockwise seen from outside
};

// Zero level set of the TSDF where all eight corners of a cell have been observed with at
// least min_weight.
TriangleMesh extractMesh(const TsdfVolume& volume, float min_weight = 1.f);

// Triangles of one cube case: corner k at (k & 1, k >> 1 & 1, k >> 2), bit k of `inside` set
// when corner k is inside (negative). Each triangle lists three cube edges (0..11); edge e
// joins corners cubeEdgeCorners(e).
const std::vector<Eigen::Vector3i>& cubeCaseTriangles(int inside);
Eigen::Vector2i cubeEdgeCorners(int edge);

void writePly(const TriangleMesh& mesh, const std::string& path);  // binary little endian
TriangleMesh readPly(const std::string& path);                     // what writePly writes

}  // namespace marvis_tracking
