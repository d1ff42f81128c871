// Foot spheres against the heightfield, analytically: the nearest point of each surface feature
// of the terrain near each foot centre, and up to kMaxFeatureContacts contacts per foot closer
// than the detection margin.
//
// Surface model. The terrain is the solid S = {(x, y, z) : z <= Height(x, y)} of
// terrains::Heightfield (border continued by clamping, as Height() does). Its boundary is made of
//   - top patches: the bilinear patch of each smooth cell (the same function as Height(), not a
//     triangulation, so a surface point found here satisfies z = Height(x, y) to rounding), and
//     the flat top of each blocky cell;
//   - vertical walls on the cell edges where neighbouring cells disagree: between the two cells'
//     edge height lines (a blocky top, a bilinear edge, or one of each).
// Distances are measured to this boundary in 3D, so a foot against a stair riser gets a
// horizontal normal, one over a step edge the rounded-edge normal, and one inside a block is
// pushed out the shortest way (through a wall or the top).
//
// Several contacts per foot. One contact (the nearest point) lets a foot that stands on a tread
// and slides into the riser, or sits in a valley of rough ground, reach the second surface
// unconstrained: it is caught a step late, up to speed * dt deep (the 100k-step stress test of
// tests/engine/contact_test.cc, deepest contact: 2.2-4.4 cm on rough, stairs_down and obstacles
// before this scheme, 1.5-1.9 cm with it; flat ground 1.7 cm either way). So each foot gets the
// nearest point of every feature (cell top, wall) within its detection range that is a local
// minimum of the distance to the whole surface, up to kMaxFeatureContacts, nearest first. A
// feature's nearest point is not a local minimum when it also lies on another feature with a
// strictly nearer point (the nearest point of a floor cell on its edge with a coplanar neighbour,
// of a tread on the riser below it); among the rest, one whose normal is within 15 degrees of a
// nearer kept one is dropped as redundant. A foot in a stair corner thus gets the tread and the
// riser, one on a flat floor or a ridge exactly one. Where every cell within range is level at one
// height (most of a flat tile) the point straight below is the answer without a search, which keeps
// flat ground as cheap as one nearest point. The contact solver gives the nearest point the
// friction cone and the others only their normal rows, and solves a foot's contacts together
// (engine/contact.h, ConstraintBlock).

#pragma once

#include <array>

#include "engine/contact.h"
#include "engine/data.h"
#include "engine/model.h"
#include "engine/spatial.h"
#include "terrains/heightfield.h"

namespace springbok::engine {

/// The terrain point nearest to a query point, with its signed distance.
struct TerrainProximity {
  double distance = 0.0;     // signed distance from the query point to the surface (m): > 0 above
                             // (outside the terrain), < 0 inside it
  Vec3 p_W = Vec3::Zero();   // nearest surface point, in W (m)
  Vec3 n_W = Vec3::UnitZ();  // unit normal at p_W pointing out of the terrain, in W; for a point
                             // off the surface, parallel to the query point minus p_W
};

/// Signed distance from p_W [m, W] to the terrain surface (see the file comment) and the nearest
/// surface point, over every cell within the search radius of p_W (so any foot-radius to
/// cell-size ratio is handled): `max_distance` >= 0 [m] for a point above the terrain; for a
/// point inside, its vertical depth under Height(), capped at max(max_distance, 4 cell sizes).
/// Exact whenever the nearest point is within that radius; otherwise the result is still a
/// surface point, at least max_distance away (inside deeper than the cap: the nearest point
/// within the cap, at worst straight up).
/// Smooth cells: the closest point on the true bilinear patch by projected Newton from the
/// vertical projection (to ~1e-13 m), restricted to the part of the cell that can beat the best
/// point so far; where the squared distance is not convex there (|z_xy| |z - p_z| >= 0.9, a
/// strongly twisted cell), a 1-D search along the patch's straight rulings (17 samples, then
/// regula falsi in the best bracket, or golden section). Blocky tops and walls: closed form.
/// A non-finite p_W gives distance = +infinity. Never allocates.
TerrainProximity NearestTerrainPoint(const terrains::Heightfield& terrain, const Vec3& p_W,
                                     double max_distance);

/// Whether no point of the terrain (the solid S of the file comment) lies within `radius` [m] of
/// the segment from a_W to b_W [m, W]: a certificate, one-sided. true proves that the segment's
/// swept sphere of that radius is clear of S; false means only that the bound below could not
/// prove it. Per cell whose square, grown by the radius, the segment crosses: a blocky column
/// lies under the plane of its top, and a bilinear patch z = f(u, w) (u, w in [0, 1] across the
/// cell) under both planes through three of its corners that contain the diagonal along which f
/// is convex, i.e. below its chord (with D = z11 - z10 - z01 + z00 the twist, f minus such a
/// plane is -|D| times u (1 - w), w (1 - u), u w or (1 - u)(1 - w): <= 0 over the whole cell, 0
/// at the corners and along the edges, -|D| / 4 at the centre). Each point of the segment over
/// that grown square must clear one of the planes by more than the radius, perpendicularly; where
/// it does not, the cell's four quarters (bilinear patches with a quarter of the twist) are tried
/// (one halving). false for a non-finite end point or radius, or a segment over more than
/// kMaxClearanceCells cells. Exact to rounding (the quarters' corner heights are rounded
/// averages). Cost: a few tens of flops per cell. Never allocates.
bool SegmentClearOfTerrain(const terrains::Heightfield& terrain, const Vec3& a_W, const Vec3& b_W,
                           double radius);

/// SegmentClearOfTerrain's limit on the cells it visits.
inline constexpr int kMaxClearanceCells = 16;

/// Most contacts one foot gets (file comment).
inline constexpr int kMaxFeatureContacts = kMaxFootContacts;

/// The nearest point of each distinct surface feature within max_distance [m] of p_W [m, W] that
/// is a local minimum of the distance to the surface (file comment), nearest first, at most
/// kMaxFeatureContacts, each as NearestTerrainPoint reports it (distance >= 0). A point inside
/// the terrain gets the one shortest way out, NearestTerrainPoint(p_W, max_distance) (negative
/// distance, at any depth). Returns how many were written to *out; 0 for a non-finite p_W or when
/// no feature is within max_distance. Never allocates.
int NearestTerrainFeatures(const terrains::Heightfield& terrain, const Vec3& p_W,
                           double max_distance,
                           std::array<TerrainProximity, kMaxFeatureContacts>* out);

/// Foot-sphere contacts: for each leg l with foot centre c = data.p_WF[l] (from
/// ForwardKinematics) and radius r = model.foot_radius, the nearest points of the terrain's
/// features (NearestTerrainFeatures with max_distance r + margin), each a contact. The margin is
/// contact_margin plus 1.5 dt times the foot centre's speed (from data.v_body), so that a foot
/// faster than margin / dt is still caught the step before it reaches the surface. For each feature
/// point whose gap d - r < margin (d the signed distance of c to it), adds a Contact: body = the
/// leg's shank (1 + 3 l + 2), leg = l, shape = -1, n_W = the unit normal out of the terrain
/// (towards c when c is outside, away from it when inside), p_W = c - r n_W (the sphere's deepest
/// point), depth = r - d [m] (> 0 overlapping). Feet with a non-finite centre get no contact.
/// Appends to *contacts (does not clear it); never allocates.
void CollideFeet(const Model& model, const terrains::Heightfield& terrain, const Data& data,
                 ContactSet* contacts);

/// Speed of leg `leg`'s foot sphere centre [m/s] given the velocity of its shank (the KFE body)
/// in the shank's frame.
double FootSpeed(const Model& model, int leg, const Motion& v_shank);

/// The detection margin of a foot moving at `speed`: contact_margin plus 1.5 dt speed [m], the
/// distance it can travel in the step with headroom for the step's acceleration.
double FootMargin(const Model& model, double speed);

}  // namespace springbok::engine
