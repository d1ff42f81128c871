// Collision of the robot's body shapes (Model::collision_shapes: base box, thigh and shank
// capsules) with the heightfield, analytically on the exact terrain surface of
// engine/foot_collision.h.
//
// Every shape is first culled: its world AABB against terrain.MaxHeight over its xy footprint; a
// shape whose AABB bottom is above that maximum plus its contact margin is skipped (flat walking
// pays only this: tens of ns per shape). The margin is model.options.contact_margin
// plus the distance the shape can travel in the step (speculative, up to kMaxSpeculativeTravel).
//
// Capsules (the segment p(t) = a + t (b - a), t in [0, 1], swept by radius r; no FCL). The gap
// along the segment is g(t) = d(p(t)) - r, d the signed distance of NearestTerrainPoint to the
// true terrain surface (bilinear smooth patches, blocky tops and vertical walls, border
// continued: the surface the feet see), whose outward normal n also gives the exact slope
// g'(t) = n . (b - a).
//   1. Scan: g and g' at an even number of equally spaced t, spacing no coarser than half a cell
//      (at least both ends and the middle); an interval whose AABB is clear by the margin of the
//      terrain's maximum under the whole capsule, or whose swept sphere SegmentClearOfTerrain
//      certifies clear (per-cell planes over the surface, engine/foot_collision.h), is skipped. An
//      interval that may dip below the margin (by the 1-Lipschitz bound) although its ends' slopes
//      have one sign is bisected, up to 3 times, when its cubic Hermite interpolant of (g, g') has
//      a hidden stationary point (a bump narrower than the spacing) or its ends' nearest features
//      differ (normals more than about 25 degrees apart: a crease of g between two edges hides a
//      minimum from the interpolant).
//   2. Local minima: between the last sample where g descends and the next where it rises, the
//      minimum is refined by a safeguarded (Illinois) regula falsi on g' (at most 12 more distance
//      queries; a kink of g, where g' jumps, is found the same way), from where one of the
//      capsule's contacts of the last step lies along it now if one lies in the bracket. A bracket
//      can hold two (one on each of two edges, a crease between them): the parts of it the
//      refinement's final bracket left out are examined as in 1.
//   3. Contact points: each minimum and each end with g < margin (for a capsule whose
//      speculative travel exceeds its radius, every sample with g < margin as well: it may turn
//      in the step by more than contacts at its minima hold), and each far end of a line
//      contact: where the segment, within about 17 degrees of parallel to a planar face (a blocky
//      top or wall) and within the margin of it, leaves the face's region (bisected between a
//      sample on the face and the next off it, to 0.5 mm). A capsule lying along a wall past its
//      corner otherwise rests on one end only and rotates into the corner. A sphere p(t)'s deepest
//      point p(t) - r n is used where it lies on the capsule's surface (a smooth interior minimum,
//      n . axis = 0, or an end where g rises into the segment); otherwise (an end where g
//      descends into the segment, kept only while n points into the capsule so that a capsule
//      lying on flat ground rests on both ends; or a kink with the axis inside the terrain) the
//      point of the cross-section circle at t deepest along -n, at its depth below the tangent
//      plane at p(t)'s nearest terrain point.
//      The sphere at each such t also gets a candidate for every other terrain feature within
//      r + margin of p(t) (NearestTerrainFeatures, as the feet), with that feature's normal: a
//      shank over a step's inner corner touches both top edges there.
//   4. Contacts: the deepest first, skipping any within 2 cm along the segment of one already
//      taken with a normal within about 25 degrees of its own, at most kMaxContactsPerShape;
//      n_W = n, depth = -g for sphere points. Exact on any
//      cell layout (a capsule across a valley or over cell edges gets the true depth at each
//      minimum). About 10-20 distance queries, 5-8 us, per touching capsule; never allocates.
//
// Boxes (no FCL either). An earlier version sent the box and convex terrain pieces through FCL's
// GJK/EPA (a bilinear cell as two triangles, a blocky cell as a column): the base box dropping
// between stepping stones reached 7-11 cm penetration in the stress test of
// tests/engine/contact_test.cc, and each touching column cost 2-3 heap allocations inside FCL.
// Now, on the exact terrain surface as the capsules:
//   1. Box points against the terrain: the 8 corners and points along the 12 edges, spaced no
//      coarser than half a cell or 5 cm, each (unless the terrain's maximum near it is below it by
//      the margin) with NearestTerrainPoint: a point with signed distance d < margin is a
//      candidate with n = the outward normal at its nearest terrain point, depth = -d.
//   2. Terrain features against the box: the segments where the terrain can poke into a box face
//      between those points (the penetration of a flat face by a piecewise bilinear surface is
//      largest at a terrain vertex, on a terrain edge, or on the face's boundary, which 1 covers):
//      every edge of a smooth cell, the top edges of a blocky column above its neighbour, and its
//      vertical corner edges where two such top edges meet. Each segment, clipped to the box
//      grown by the margin, picks its contact direction by least overlap (SAT: how far the box
//      must move along it to clear the segment) over the box's six face normals and the six
//      edge-edge directions (segment x box edge axis, both signs), among the admissible ones:
//      upward, within 30 degrees of a smooth ridge's normal cone, or for a column's edge not
//      pointing into the column (within 120 degrees of its outward bisector), so a stone edge
//      under the box's bottom face pushes the box up and one against its side pushes it
//      sideways, never through the stone (the least overlap over all directions must be
//      admissible, else no contact). For a face: the segment's two endpoints over it are
//      candidates, depth = their distance past the face plane, p_W = their projection onto the
//      face (the robot's point), n_W = the face's inward normal. For an edge-edge direction: one
//      candidate, the box edge's closest point to the segment, depth = the overlap.
//   3. Reduction: candidates closer than 1 mm with similar normals merge (deepest kept); then at
//      most kMaxContactsPerShape chosen for a large support polygon (deepest, farthest, largest
//      triangle, largest quadrilateral), from the overlapping or touching (gap below 0.5 mm)
//      candidates first and then from the rest (a box face across stone edges overlaps or rests
//      along a line, and gaps beyond it would span a larger polygon), so a resting box gets its
//      corners, plus up to 4 more,
//      deepest first, whose normals differ from all chosen (a box against a wall and a top).
// Never allocates.
//
// Box edges against column walls. A box edge crossing a column's wall at an angle needs the
// edge-edge axes of step 2: traced case (obstacles, seed 3, difficulty 1; base at (3.40393,
// 2.44225, 0.14533), quaternion w,x,y,z (0.88208, -0.41718, 0.20196, -0.08431)), the box yawed
// ~19 degrees to the wall y = 2.7 of a block over [3.1, 3.3] x [2.7, 2.9], 0.2368 high: its edge
// points inside the block have their way out (-y) too far along the edge for step 1
// (kBoxPointSlack), and on the box's face axes alone the block's vertical corner edge's least
// overlap is the box's top face (it would push the box down): no contact, and the box sank 3.5 cm.
#pragma once

#include "engine/contact.h"
#include "engine/data.h"
#include "engine/model.h"
#include "terrains/heightfield.h"

namespace springbok::engine {

/// Most contacts one collision shape contributes per step (a box: up to 4 more, file comment).
inline constexpr int kMaxContactsPerShape = 4;

/// The detection margin of a shape grows by the distance it can travel in the step (1.5 dt times
/// its fastest point's speed), up to this much (m), so that a fast thigh or a falling base is
/// caught the step before it reaches the ground.
inline constexpr double kMaxSpeculativeTravel = 0.1;

/// Finds the contacts of every body collision shape with the terrain and appends them to
/// `contacts` (Contact::shape = shape index, body = its body, leg = -1; p_W the deepest point of
/// the robot shape, n_W the unit normal from the terrain into the robot, depth > 0 overlapping,
/// down to minus the shape's margin (see the file comment) for gaps within it). Needs data.X_WB
/// and data.v_body (ForwardKinematics); data.solver.previous, the last step's contacts, only
/// picks where the capsules' refinements start. Never allocates.
void CollideBodies(const Model& model, const terrains::Heightfield& terrain, const Data& data,
                   ContactSet* contacts);

/// An upper bound on the speed of any point of `shape` [m/s] given the velocity of its body in
/// the body's frame.
double ShapeSpeed(const CollisionShape& shape, const Motion& v_b);

/// The detection margin of a shape whose points move at most at `speed`: contact_margin plus
/// 1.5 dt speed (the distance they can travel in the step, with headroom for the step's
/// acceleration), the second term at most kMaxSpeculativeTravel [m].
double ShapeMargin(const Model& model, double speed);

}  // namespace springbok::engine
