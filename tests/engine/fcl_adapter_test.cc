// The FCL adapter's narrow phase (engine/fcl_adapter.h): FCL's normal and depth conventions,
// turned into springbok's (normal from the terrain into the robot, positive depth).
#include "engine/fcl_adapter.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

namespace springbok::engine {
namespace {

constexpr double kTol = 1e-6;

// FCL reports normals from o1 to o2 (robot to terrain) and, on its GJK/EPA path, negated
// depths; the adapter must flip the normals so that they point from the terrain into the robot
// (GJK/EPA and box-box paths) and report positive depths.
TEST(FclAdapterTest, NormalPointsFromTheTerrainIntoTheRobot) {
  fcl_adapter::ShapeGeometry capsule;
  capsule.radius = 0.04;
  capsule.half_length = 0.1;
  fcl_adapter::ShapeGeometry box;
  box.is_box = true;
  box.half_extents[0] = box.half_extents[1] = box.half_extents[2] = 0.05;
  const std::vector<fcl_adapter::ShapeGeometry> shapes = {capsule, box};
  const fcl_adapter::ScenePtr scene = fcl_adapter::MakeScene(shapes, 0.0);

  fcl_adapter::TerrainPiece triangle;  // z = 0, large
  const double a[3] = {-1, -1, 0}, b[3] = {1, -1, 0}, c[3] = {0, 1, 0};
  std::copy(a, a + 3, triangle.a);
  std::copy(b, b + 3, triangle.b);
  std::copy(c, c + 3, triangle.c);
  fcl_adapter::TerrainPiece column;  // top at z = 0
  column.is_box = true;
  column.center[2] = -0.5;
  column.half_extents[0] = column.half_extents[1] = column.half_extents[2] = 0.5;

  const double identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const double capsule_p[3] = {0.0, 0.0, 0.1 + 0.04 - 0.01};  // vertical, 1 cm deep
  const double box_p[3] = {0.0, 0.0, 0.05 - 0.01};
  std::vector<fcl_adapter::RawContact> out(8);
  for (const fcl_adapter::TerrainPiece& piece : {triangle, column}) {
    for (int shape = 0; shape < 2; ++shape) {
      const int n = fcl_adapter::Collide(scene.get(), shape, identity,
                                         shape == 0 ? capsule_p : box_p, {&piece, 1}, out);
      ASSERT_GE(n, 1);
      for (int k = 0; k < n; ++k) {
        EXPECT_NEAR(out[k].n_W[2], 1.0, kTol) << "piece box " << piece.is_box << " shape " << shape;
        // FCL's depth (boxes; triangles report an overlap test only).
        if (piece.is_box) {
          EXPECT_NEAR(out[k].depth, 0.01, kTol) << "shape " << shape;
        }
      }
    }
  }
}

}  // namespace
}  // namespace springbok::engine
