// Compiled for the generic x86-64 architecture, like the distribution's FCL (see fcl_adapter.h).
// Do not include Eigen-using springbok headers here.
#include "engine/fcl_adapter.h"

#include <fcl/fcl.h>

#include <cmath>
#include <vector>

namespace springbok::engine::fcl_adapter {

class Scene {
 public:
  Scene(std::span<const ShapeGeometry> shapes, double inflation) : inflation_(inflation) {
    for (const ShapeGeometry& s : shapes) {
      if (s.is_box) {
        boxes_.emplace_back(2.0 * (s.half_extents[0] + inflation),
                            2.0 * (s.half_extents[1] + inflation),
                            2.0 * (s.half_extents[2] + inflation));
        index_.push_back(static_cast<int>(boxes_.size()) - 1);
      } else {
        capsules_.emplace_back(s.radius + inflation, 2.0 * s.half_length);
        index_.push_back(-static_cast<int>(capsules_.size()));
      }
    }
    // Box-box clipping reports up to 4 points; the GJK/EPA pairs one.
    contacts_.reserve(8);
  }

  int Collide(int shape, const double R_WS[9], const double p_WS[3],
              std::span<const TerrainPiece> pieces, std::span<RawContact> out) {
    fcl::Transform3d X_WS = fcl::Transform3d::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) X_WS.linear()(r, c) = R_WS[3 * r + c];
      X_WS.translation()(r) = p_WS[r];
    }
    const int k = index_[shape];
    int count = 0;
    for (std::size_t i = 0; i < pieces.size() && count < static_cast<int>(out.size()); ++i) {
      const TerrainPiece& piece = pieces[i];
      contacts_.clear();
      if (k >= 0) {
        CollidePiece(boxes_[k], X_WS, piece);
      } else {
        CollidePiece(capsules_[-k - 1], X_WS, piece);
      }
      for (const fcl::ContactPointd& cp : contacts_) {
        if (count == static_cast<int>(out.size())) break;
        RawContact& rc = out[count++];
        rc.piece = static_cast<int>(i);
        for (int d = 0; d < 3; ++d) {
          rc.pos[d] = cp.pos(d);
          rc.n_W[d] = cp.normal(d);
        }
        rc.depth = cp.penetration_depth;
      }
    }
    return count;
  }

 private:
  // Appends the contacts of `shape` with `piece` to contacts_, in springbok's convention.
  template <typename Shape>
  void CollidePiece(const Shape& shape, const fcl::Transform3d& X_WS, const TerrainPiece& piece) {
    if (piece.is_box) {
      terrain_box_.side =
          2.0 * fcl::Vector3d(piece.half_extents[0], piece.half_extents[1], piece.half_extents[2]);
      fcl::Transform3d X_WT = fcl::Transform3d::Identity();
      X_WT.translation() = fcl::Vector3d(piece.center[0], piece.center[1], piece.center[2]);
      solver_.shapeIntersect(shape, X_WS, terrain_box_, X_WT, &contacts_);
      for (fcl::ContactPointd& cp : contacts_) {
        // FCL 0.7 (GJKSolver_indep's GJK/EPA and box-box) reports the normal from o1 (the robot)
        // to o2 (the terrain); ours points from the terrain into the robot. The GJK/EPA path
        // also negates the depth (box-box does not).
        cp.normal = -cp.normal;
        cp.penetration_depth = std::abs(cp.penetration_depth) - inflation_;
      }
      return;
    }
    // A triangle: GJK's overlap test only (no EPA, no allocation); the caller uses the face
    // normal, so report it with the centroid.
    const fcl::Vector3d a(piece.a[0], piece.a[1], piece.a[2]);
    const fcl::Vector3d b(piece.b[0], piece.b[1], piece.b[2]);
    const fcl::Vector3d c(piece.c[0], piece.c[1], piece.c[2]);
    terrain_triangle_.a = a;
    terrain_triangle_.b = b;
    terrain_triangle_.c = c;
    const bool separated = solver_.shapeDistance(shape, X_WS, terrain_triangle_,
                                                 fcl::Transform3d::Identity(), nullptr);
    if (separated) return;
    fcl::Vector3d n = (b - a).cross(c - a).normalized();
    if (n.z() < 0.0) n = -n;
    contacts_.emplace_back(n, (a + b + c) / 3.0, 0.0);
  }

  double inflation_;
  std::vector<fcl::Boxd> boxes_;
  std::vector<fcl::Capsuled> capsules_;
  std::vector<int> index_;  // per shape: >= 0 index into boxes_, < 0 -(index into capsules_) - 1
  fcl::Boxd terrain_box_;
  fcl::TrianglePd terrain_triangle_{fcl::Vector3d::Zero(), fcl::Vector3d::UnitX(),
                                    fcl::Vector3d::UnitY()};
  fcl::detail::GJKSolver_indep<double> solver_;
  std::vector<fcl::ContactPointd> contacts_;
};

void SceneDeleter::operator()(Scene* scene) const { delete scene; }

ScenePtr MakeScene(std::span<const ShapeGeometry> shapes, double inflation) {
  return ScenePtr(new Scene(shapes, inflation));
}

int Collide(Scene* scene, int shape, const double R_WS[9], const double p_WS[3],
            std::span<const TerrainPiece> pieces, std::span<RawContact> out) {
  return scene->Collide(shape, R_WS, p_WS, pieces, out);
}

}  // namespace springbok::engine::fcl_adapter
