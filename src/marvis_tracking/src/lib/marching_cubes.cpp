#include "marvis_tracking/marching_cubes.hpp"

#include "marvis_msgs/atomic_file.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

namespace marvis_tracking {
namespace {

Eigen::Vector3f cornerPosition(int k) { return Eigen::Vector3f(float(k & 1), float((k >> 1) & 1), float(k >> 2)); }

struct CubeTopology {
  std::array<Eigen::Vector2i, 12> edges;
  std::array<std::array<int, 4>, 6> face_corners;  // cyclic order
  std::array<std::vector<Eigen::Vector3i>, 256> cases;

  int edgeOf(int a, int b) const {
    for (int e = 0; e < 12; ++e)
      if ((edges[e].x() == a && edges[e].y() == b) || (edges[e].x() == b && edges[e].y() == a)) return e;
    throw std::logic_error("no such cube edge");
  }

  CubeTopology() {
    int n = 0;
    for (int a = 0; a < 8; ++a)
      for (int bit = 1; bit < 8; bit <<= 1)
        if (!(a & bit)) edges[std::size_t(n++)] = Eigen::Vector2i(a, a | bit);
    int f = 0;
    for (int axis = 0; axis < 3; ++axis)
      for (int side = 0; side < 2; ++side) {
        const int b = 1 << ((axis + 1) % 3), c = 1 << ((axis + 2) % 3), base = side << axis;
        face_corners[std::size_t(f++)] = {base, base | b, base | b | c, base | c};
      }
    for (int inside = 0; inside < 256; ++inside) cases[std::size_t(inside)] = triangulate(inside);
  }

  // Segments of the iso-line on each face, joined into closed polygons, fanned into
  // triangles and oriented so that their normal points from inside to outside.
  std::vector<Eigen::Vector3i> triangulate(int inside) const {
    auto in = [&](int k) { return (inside >> k) & 1; };
    std::array<std::vector<int>, 12> neighbours;
    for (const auto& c : face_corners) {
      std::vector<int> cut;  // intersected edges in cyclic order, with the corner before each
      for (int i = 0; i < 4; ++i)
        if (in(c[std::size_t(i)]) != in(c[std::size_t((i + 1) % 4)])) cut.push_back(i);
      auto link = [&](int e1, int e2) {
        neighbours[std::size_t(e1)].push_back(e2);
        neighbours[std::size_t(e2)].push_back(e1);
      };
      auto edge = [&](int i) { return edgeOf(c[std::size_t(i % 4)], c[std::size_t((i + 1) % 4)]); };
      if (cut.size() == 2) {
        link(edge(cut[0]), edge(cut[1]));
      } else if (cut.size() == 4) {
        // Ambiguous face: cut off each inside corner on its own.
        for (int i = 0; i < 4; ++i)
          if (in(c[std::size_t(i)])) link(edge(i + 3), edge(i));
      }
    }
    std::vector<Eigen::Vector3i> triangles;
    std::array<bool, 12> used{};
    for (int start = 0; start < 12; ++start) {
      if (used[std::size_t(start)] || neighbours[std::size_t(start)].size() != 2) continue;
      std::vector<int> polygon{start};
      used[std::size_t(start)] = true;
      int prev = start, cur = neighbours[std::size_t(start)][0];
      while (cur != start) {
        polygon.push_back(cur);
        used[std::size_t(cur)] = true;
        const auto& nb = neighbours[std::size_t(cur)];
        const int next = nb[0] == prev ? nb[1] : nb[0];
        prev = cur;
        cur = next;
      }
      // Outward: from each edge's inside corner to its outside corner, summed.
      Eigen::Vector3f outward = Eigen::Vector3f::Zero();
      for (int e : polygon) {
        const Eigen::Vector2i ab = edges[std::size_t(e)];
        const Eigen::Vector3f d = cornerPosition(ab.y()) - cornerPosition(ab.x());
        if (in(ab.x()))
          outward += d;
        else
          outward -= d;
      }
      auto mid = [&](int e) -> Eigen::Vector3f {
        return 0.5f * (cornerPosition(edges[std::size_t(e)].x()) + cornerPosition(edges[std::size_t(e)].y()));
      };
      // One winding for the whole polygon (its area vector against the outward direction),
      // so that its fan triangles agree with each other and with the neighbours.
      Eigen::Vector3f area = Eigen::Vector3f::Zero();
      for (std::size_t i = 1; i + 1 < polygon.size(); ++i)
        area += (mid(polygon[i]) - mid(polygon[0])).cross(mid(polygon[i + 1]) - mid(polygon[0]));
      if (area.dot(outward) < 0) std::reverse(polygon.begin(), polygon.end());
      for (std::size_t i = 1; i + 1 < polygon.size(); ++i)
        triangles.emplace_back(polygon[0], polygon[i], polygon[i + 1]);
    }
    return triangles;
  }
};

const CubeTopology& topology() {
  static const CubeTopology t;
  return t;
}

}  // namespace

const std::vector<Eigen::Vector3i>& cubeCaseTriangles(int inside) {
  if (inside < 0 || inside > 255) throw std::out_of_range("cube case must be 0..255");
  return topology().cases[std::size_t(inside)];
}

Eigen::Vector2i cubeEdgeCorners(int edge) {
  if (edge < 0 || edge > 11) throw std::out_of_range("cube edge must be 0..11");
  return topology().edges[std::size_t(edge)];
}

TriangleMesh extractMesh(const TsdfVolume& volume, float min_weight) {
  const CubeTopology& topo = topology();
  const Eigen::Vector3i dims = volume.voxelDims();
  TriangleMesh mesh;
  std::unordered_map<uint64_t, int> edge_vertex;
  const float max_jump = 6.f / volume.params().truncation_voxels;
  volume.forEachBlock([&](const Eigen::Vector3i& block, const TsdfBlock&) {
    for (int z = 0; z < kBlockSide; ++z)
      for (int y = 0; y < kBlockSide; ++y)
        for (int x = 0; x < kBlockSide; ++x) {
          const Eigen::Vector3i base = block * kBlockSide + Eigen::Vector3i(x, y, z);
          float value[8];
          int inside = 0;
          bool observed = true;
          for (int k = 0; k < 8 && observed; ++k) {
            const TsdfVoxel* v = volume.voxel(base + Eigen::Vector3i(k & 1, (k >> 1) & 1, k >> 2));
            observed = v && v->weight >= min_weight;
            if (!observed) break;
            value[k] = v->sdf();
            if (v->sdf_q < 0) inside |= 1 << k;
          }
          if (!observed || inside == 0 || inside == 255) continue;
          // A sign change far steeper than a surface gives (about 1/8 per voxel at a
          // truncation of 8 voxels) separates seen free space from an occluded back: no surface.
          bool steep = false;
          for (const Eigen::Vector2i& ab : topo.edges)
            if (((inside >> ab.x()) & 1) != ((inside >> ab.y()) & 1) &&
                std::abs(value[ab.x()] - value[ab.y()]) > max_jump)
              steep = true;
          if (steep) continue;
          const auto& tris = topo.cases[std::size_t(inside)];
          int ids[12];
          std::fill(std::begin(ids), std::end(ids), -1);
          for (const Eigen::Vector3i& t : tris) {
            Eigen::Vector3i f;
            for (int i = 0; i < 3; ++i) {
              const int e = t[i];
              if (ids[e] < 0) {
                const Eigen::Vector2i ab = topo.edges[std::size_t(e)];
                const int axis = ab.y() - ab.x() == 1 ? 0 : ab.y() - ab.x() == 2 ? 1 : 2;
                const Eigen::Vector3i lo = base + Eigen::Vector3i(ab.x() & 1, (ab.x() >> 1) & 1, ab.x() >> 2);
                const uint64_t key = ((uint64_t(lo.z()) * uint64_t(dims.y()) + uint64_t(lo.y())) * uint64_t(dims.x()) +
                                      uint64_t(lo.x())) *
                                         3 +
                                     uint64_t(axis);
                auto it = edge_vertex.find(key);
                if (it == edge_vertex.end()) {
                  const float a = value[ab.x()], b = value[ab.y()];
                  const float s = a / (a - b);
                  const Eigen::Vector3f pa = volume.voxelCentre(lo);
                  Eigen::Vector3f p = pa;
                  p[axis] += s * volume.voxelSize();
                  Eigen::Vector3f n;
                  if (!volume.normalAt(p, n)) n = Eigen::Vector3f::Zero();
                  it = edge_vertex.emplace(key, int(mesh.vertices.size())).first;
                  mesh.vertices.push_back(p);
                  mesh.normals.push_back(n);
                }
                ids[e] = it->second;
              }
              f[i] = ids[e];
            }
            mesh.triangles.push_back(f);
          }
        }
  });
  return mesh;
}

void writePly(const TriangleMesh& mesh, const std::string& path) {
  marvis_msgs::writeFileAtomically(path, "PLY file", [&](std::ostream& out) {
    out << "ply\nformat binary_little_endian 1.0\ncomment MARVIS reference model (metres, patient_head frame)\n"
        << "element vertex " << mesh.vertices.size() << "\nproperty float x\nproperty float y\nproperty float z\n"
        << "property float nx\nproperty float ny\nproperty float nz\n"
        << "element face " << mesh.triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
      out.write(reinterpret_cast<const char*>(mesh.vertices[i].data()), 3 * sizeof(float));
      const Eigen::Vector3f n = i < mesh.normals.size() ? mesh.normals[i] : Eigen::Vector3f::Zero();
      out.write(reinterpret_cast<const char*>(n.data()), 3 * sizeof(float));
    }
    const unsigned char three = 3;
    for (const Eigen::Vector3i& t : mesh.triangles) {
      out.write(reinterpret_cast<const char*>(&three), 1);
      out.write(reinterpret_cast<const char*>(t.data()), 3 * sizeof(int));
    }
  });
}

TriangleMesh readPly(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open PLY file " + path);
  std::string line;
  std::size_t n_vertices = 0, n_faces = 0;
  bool binary = false;
  while (std::getline(in, line) && line != "end_header") {
    std::istringstream ss(line);
    std::string word, kind;
    ss >> word;
    if (word == "format") binary = line.find("binary_little_endian") != std::string::npos;
    if (word == "element") {
      ss >> kind;
      (kind == "vertex" ? n_vertices : n_faces) = 0;
      ss >> (kind == "vertex" ? n_vertices : n_faces);
    }
  }
  if (!binary || line != "end_header") throw std::runtime_error(path + ": not a binary PLY written by MARVIS");
  if (n_vertices > 100000000 || n_faces > 200000000) throw std::runtime_error(path + ": absurd PLY element count");
  TriangleMesh mesh;
  mesh.vertices.resize(n_vertices);
  mesh.normals.resize(n_vertices);
  for (std::size_t i = 0; i < n_vertices; ++i) {
    in.read(reinterpret_cast<char*>(mesh.vertices[i].data()), 3 * sizeof(float));
    in.read(reinterpret_cast<char*>(mesh.normals[i].data()), 3 * sizeof(float));
  }
  mesh.triangles.resize(n_faces);
  for (std::size_t i = 0; i < n_faces; ++i) {
    unsigned char count = 0;
    in.read(reinterpret_cast<char*>(&count), 1);
    if (count != 3) throw std::runtime_error(path + ": PLY face is not a triangle");
    in.read(reinterpret_cast<char*>(mesh.triangles[i].data()), 3 * sizeof(int));
  }
  if (!in) throw std::runtime_error(path + ": truncated PLY file");
  for (const Eigen::Vector3i& t : mesh.triangles)
    if ((t.array() < 0).any() || (t.array() >= int(n_vertices)).any())
      throw std::runtime_error(path + ": PLY face index out of range");
  return mesh;
}

}  // namespace marvis_tracking
