// Collision of the robot's body shapes (Model::collision_shapes: base box, thigh and shank
// capsules) with the heightfield: capsules analytically on the exact terrain surface of
// engine/foot_collision.h, boxes through FCL's narrow phase (engine/fcl_adapter.h).
//
// Every shape is first culled: its world AABB against terrain.MaxHeight over its xy footprint; a
// shape whose AABB bottom is above that maximum plus its contact margin is skipped (flat walking
// pays only this: no allocation, tens of ns per shape). The margin is model.options.contact_margin
// plus the distance the shape can travel in the step (speculative, up to kMaxSpeculativeTravel).
//
// Capsules (the segment p(t) = a + t (b - a), t in [0, 1], swept by radius r; no FCL). The gap
// along the segment is g(t) = d(p(t)) - r, d the signed distance of NearestTerrainPoint to the
// true terrain surface (bilinear smooth patches, blocky tops and vertical walls, border
// continued: the surface the feet see), whose outward normal n also gives the exact slope
// g'(t) = n . (b - a).
//   1. Scan: g and g' at an even number of equally spaced t, spacing no coarser than
//      min(cell_size / 4, r) (at least both ends and the middle), in chunks of 4 intervals; a
//      chunk whose AABB is clear of terrain.MaxHeight by the margin is skipped. An interval whose
//      cubic Hermite interpolant of (g, g') has a hidden stationary point that may dip below the
//      margin (a bump narrower than the spacing) is bisected, up to 3 times.
//   2. Local minima: between the last sample where g descends and the next where it rises, the
//      minimum is refined by a safeguarded (Illinois) regula falsi on g' (at most 12 more distance
//      queries; a kink of g, where g' jumps, is found the same way).
//   3. Contact points: each minimum and each end with g < margin. A sphere p(t)'s deepest point
//      p(t) - r n is used where it lies on the capsule's surface (a smooth interior minimum,
//      n . axis = 0, or an end where g rises into the segment); otherwise (an end where g
//      descends into the segment, kept only while n points into the capsule so that a capsule
//      lying on flat ground rests on both ends; or a kink with the axis inside the terrain) the
//      point of the cross-section circle at t deepest along -n, at its depth below the tangent
//      plane at p(t)'s nearest terrain point.
//   4. Contacts: the deepest first, skipping any within 2 cm along the segment of one already
//      taken, at most kMaxContactsPerShape; n_W = n, depth = -g for sphere points. Exact on any
//      cell layout (a capsule across a valley or over cell edges gets the true depth at each
//      minimum). About 10-20 distance queries, 5-8 us, per touching capsule; never allocates.
//
// Boxes (FCL):
//   1. Local terrain: every cell under the footprint that reaches within the margin of the AABB
//      bottom becomes convex pieces: a smooth cell two triangles (split along its (i, j) -
//      (i+1, j+1) diagonal, so bilinear cells are approximated by their two planes), a blocky
//      cell an axis-aligned column from terrain.min_height() - 1 m up to its top.
//   2. Narrow phase (FCL's GJKSolver_indep), with the box grown by the margin: a triangle gets
//      GJK's overlap test and its face normal (which also avoids spurious normals at the internal
//      edges of a continuous surface); a column gets GJK/EPA (box-box: clipping) and then the
//      separating axis of least overlap among FCL's normal, its top and its walls, where walls
//      shared with a column at least as high (and normals through them) do not count: if such an
//      axis has the least overlap, the contact is spurious and dropped.
//   3. Manifold: for each normal n, the box points deepest along -n (the corners within the
//      margin whose projection lies on the piece, and the point of the box's support feature
//      nearest FCL's contact point), each with its own depth h_T(n) - n . p (h_T: the piece's
//      support value along n), so a resting box gets its corners.
//   4. Reduction: points closer than 1 mm merge (deepest kept); at most kMaxContactsPerShape
//      remain, chosen for a large support polygon (deepest, farthest, largest triangle, largest
//      quadrilateral).
#pragma once

#include <array>
#include <vector>

#include "engine/contact.h"
#include "engine/data.h"
#include "engine/fcl_adapter.h"
#include "engine/model.h"
#include "terrains/heightfield.h"

namespace springbok::engine {

/// Most contacts one collision shape contributes per step.
inline constexpr int kMaxContactsPerShape = 4;

/// The detection margin of a shape grows by the distance it can travel in the step (1.5 dt times
/// its fastest point's speed), up to this much (m), so that a fast thigh or a falling base is
/// caught the step before it reaches the ground.
inline constexpr double kMaxSpeculativeTravel = 0.1;

/// Buffers and FCL objects of CollideBodies for one robot (one Model): create once, reuse every
/// step. Not shareable between threads; make one per environment. Only boxes use them (the
/// capsule path keeps its few values on the stack).
struct BodyCollisionWorkspace {
  /// Builds the FCL geometry of model.collision_shapes (index = shape index; only the boxes' are
  /// ever used), grown by model.options.contact_margin + kMaxSpeculativeTravel.
  explicit BodyCollisionWorkspace(const Model& model);

  /// Terrain pieces are sent to FCL in batches of this many.
  static constexpr int kPieceBatch = 64;
  /// Candidate contact points of one box kept before the reduction (shallowest dropped).
  static constexpr int kMaxCandidates = 16;

  struct Candidate {
    Vec3 p_W;        // deepest robot point (m), in W
    Vec3 n_W;        // unit normal from the terrain into the robot, in W
    double depth;    // penetration along n_W (m), > 0 overlapping
    bool is_vertex;  // a box corner (kept first when the buffer is full)
  };

  int num_shapes = 0;                                // model.collision_shapes.size()
  fcl_adapter::ScenePtr scene;                       // FCL shapes and solver
  std::vector<fcl_adapter::TerrainPiece> pieces;     // (kPieceBatch), pieces of one batch
  std::array<unsigned, kPieceBatch> piece_walls{};   // internal walls of each column piece
  std::vector<fcl_adapter::RawContact> raw;          // (4 kPieceBatch), FCL's contacts
  std::array<Candidate, kMaxCandidates> candidates;  // of the current box
  int num_candidates = 0;
};

/// Finds the contacts of every body collision shape with the terrain and appends them to
/// `contacts` (Contact::shape = shape index, body = its body, leg = -1; p_W the deepest point of
/// the robot shape, n_W the unit normal from the terrain into the robot, depth > 0 overlapping,
/// down to minus the shape's margin (see the file comment) for gaps within it). Needs data.X_WB
/// (ForwardKinematics). `ws` must have been built from `model`. Capsules never allocate; nor do
/// boxes when culled or on smooth cells; each blocky column a box touches costs 2-3 small
/// allocations inside FCL (EPA's arrays, box-box's contact list).
void CollideBodies(const Model& model, const terrains::Heightfield& terrain, const Data& data,
                   BodyCollisionWorkspace* ws, ContactSet* contacts);

}  // namespace springbok::engine
