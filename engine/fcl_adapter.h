// The one place springbok talks to FCL (the Flexible Collision Library, libfcl 0.7).
//
// Why a wall of plain types: the project builds with -march=native, the distribution's FCL with
// the generic x86-64 architecture. Eigen types whose size is a multiple of 16 bytes (Isometry3d,
// Matrix4d, Vector4d, ...) get a different alignment and layout under the two, so an FCL object
// or header seen from a native translation unit corrupts memory. Hence fcl_adapter.cc is the
// only file that includes FCL; it is compiled with -march=x86-64 (engine/CMakeLists.txt), and
// this header exposes only doubles, ints, std::span and an opaque Scene. It must not include
// Eigen or any engine header. The adapter is a shared library with hidden visibility (only the
// functions below are exported), so its generic-architecture copies of inline Eigen functions
// never merge with the native copies of the same names in the rest of the program.
#pragma once

#include <memory>
#include <span>

namespace springbok::engine::fcl_adapter {

/// A robot collision shape in its own frame S. Capsule: the segment +-half_length along S's z
/// axis swept by `radius`. Box: half extents along S's axes. Lengths in m.
struct ShapeGeometry {
  bool is_box = false;
  double radius = 0.0;
  double half_length = 0.0;
  double half_extents[3] = {0.0, 0.0, 0.0};
};

/// A convex piece of terrain, in W (m): a triangle (a, b, c) of a smooth cell, or an
/// axis-aligned box (centre, half_extents) standing for a blocky cell's column.
struct TerrainPiece {
  bool is_box = false;
  double a[3] = {0.0, 0.0, 0.0};
  double b[3] = {0.0, 0.0, 0.0};
  double c[3] = {0.0, 0.0, 0.0};
  double center[3] = {0.0, 0.0, 0.0};
  double half_extents[3] = {0.0, 0.0, 0.0};
};

/// One contact as FCL's narrow phase reports it, converted to springbok's convention. For a box
/// piece: FCL's GJK/EPA (box-box: clipping) result. For a triangle: FCL's GJK overlap test only
/// (EPA costs ~4 us and two allocations per triangle and its normal is not used): pos is the
/// triangle's centroid, n_W its upward face normal, depth 0.
struct RawContact {
  int piece = 0;                    // index into the pieces passed to Collide
  double pos[3] = {0.0, 0.0, 0.0};  // FCL's contact position, in W (m)
  double n_W[3] = {0.0, 0.0, 1.0};  // unit normal from the terrain into the robot, in W
  double depth = 0.0;               // FCL's penetration depth of the uninflated shape (m)
};

/// FCL geometry and solver state reused across calls: one FCL shape per robot shape (inflated by
/// the detection margin), one terrain triangle and box rewritten per piece, the narrow-phase
/// solver and its contact buffer. Defined in fcl_adapter.cc.
class Scene;
struct SceneDeleter {
  [[gnu::visibility("default")]] void operator()(Scene* scene) const;
};
using ScenePtr = std::unique_ptr<Scene, SceneDeleter>;

/// Builds the FCL shapes of `shapes` (index = shape index), each grown by `inflation` (m) in
/// every direction (capsule radius, box half extents) so that gaps up to `inflation` are found.
[[gnu::visibility("default")]] ScenePtr MakeScene(std::span<const ShapeGeometry> shapes,
                                                  double inflation);

/// Narrow phase of robot shape `shape` (grown by the inflation) at pose X_WS (R_WS row-major,
/// p_WS in m) against each piece, with FCL's GJKSolver_indep (GJK for triangles; GJK/EPA, or
/// box-box clipping with up to 4 points, for boxes). Writes at most out.size() contacts and
/// returns how many it wrote. Allocates only inside FCL, for box pieces (EPA: two arrays;
/// box-box: its contact list).
[[gnu::visibility("default")]] int Collide(Scene* scene, int shape, const double R_WS[9],
                                           const double p_WS[3],
                                           std::span<const TerrainPiece> pieces,
                                           std::span<RawContact> out);

}  // namespace springbok::engine::fcl_adapter
