// Writing a heightfield to files a person can look at: a greyscale height image and a mesh.
//
// Both writers are atomic: they write `path` + ".tmp" and rename it over `path`, so a failed
// write never leaves a half-written file. Errors throw std::runtime_error naming the path.

#pragma once

#include <Eigen/Core>
#include <array>
#include <ostream>
#include <string>
#include <vector>

#include "terrains/heightfield.h"

namespace springbok::terrains {

/// A triangle mesh in the world frame W: vertex positions [m] and 0-based vertex index triples,
/// counter-clockwise seen from outside (top faces point up; walls face the lower side).
struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> triangles;
};

/// The terrain surface as triangles. Smooth cells share the grid vertices and give two triangles
/// each (split along the (i, j)-(i+1, j+1) diagonal, so a non-planar cell is approximated by two
/// planes); blocky cells get four vertices of their own at their top height and two triangles.
/// Between two neighbouring cells whose surfaces differ along their shared edge a vertical wall
/// joins them (one triangle per edge end where the heights differ). The outer boundary gets no
/// skirt.
TriangleMesh BuildMesh(const Heightfield& hf);

/// Summary of a written image.
struct PgmInfo {
  int width = 0;       ///< pixels = nx (x to the right)
  int height = 0;      ///< pixels = ny (y up: image row r is vertex row j = ny - 1 - r)
  double z_min = 0.0;  ///< height mapped to grey 0 [m]
  double z_max = 0.0;  ///< height mapped to grey 65535 [m]
};

/// Writes the vertex heights as a 16-bit binary PGM (P5, maxval 65535, big-endian), one pixel
/// per vertex: grey = round(65535 (z - z_min) / (z_max - z_min)) with the field's own z range
/// (all 0 for a flat field). A header comment records z_min, z_max and the cell size.
PgmInfo WritePgm(const Heightfield& hf, const std::string& path);
/// The same into a binary stream (e.g. one of an AtomicFiles set).
PgmInfo WritePgm(const Heightfield& hf, std::ostream& out);

/// Summary of a written mesh.
struct ObjInfo {
  std::size_t num_vertices = 0;
  std::size_t num_triangles = 0;
};

/// Writes BuildMesh(hf) as a Wavefront OBJ (`v x y z` lines in metres, world frame, z up, then
/// 1-based `f a b c` lines), with shortest round-trip decimal numbers.
ObjInfo WriteObj(const Heightfield& hf, const std::string& path);
/// The same into a stream.
ObjInfo WriteObj(const Heightfield& hf, std::ostream& out);

}  // namespace springbok::terrains
