#include "engine/body_collision.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "engine/foot_collision.h"

namespace springbok::engine {
namespace {

// Depth of a blocky column below the lowest terrain vertex (m): deeper than any body sinks.
constexpr double kColumnDepth = 1.0;
// Candidates closer than this merge into one (m).
constexpr double kMergeDistance = 1e-3;
// Slack of the point-on-piece test (m, and barycentric units for triangles).
constexpr double kInsideTolerance = 1e-7;
// A normal component below this counts as zero when picking a support feature.
constexpr double kFeatureTolerance = 1e-9;

// Walls of a column shared with a neighbour at least as high (bit set = internal).
constexpr unsigned kWallPlusX = 1u, kWallMinusX = 2u, kWallPlusY = 4u, kWallMinusY = 8u;

fcl_adapter::ShapeGeometry ToPlain(const CollisionShape& shape) {
  fcl_adapter::ShapeGeometry g;
  g.is_box = shape.type == CollisionShape::Type::kBox;
  g.radius = shape.radius;
  g.half_length = shape.half_length;
  for (int k = 0; k < 3; ++k) g.half_extents[k] = shape.half_extents[k];
  return g;
}

Vec3 ToVec3(const double v[3]) { return Vec3(v[0], v[1], v[2]); }
void ToArray(const Vec3& v, double out[3]) {
  for (int k = 0; k < 3; ++k) out[k] = v[k];
}

// World AABB [lo, hi] of a shape at pose X_WS (m).
void WorldAabb(const CollisionShape& shape, const Transform& X_WS, Vec3* lo, Vec3* hi) {
  Vec3 half;
  if (shape.type == CollisionShape::Type::kBox) {
    half = X_WS.R.cwiseAbs() * shape.half_extents;
  } else {
    half = shape.half_length * X_WS.R.col(2).cwiseAbs() + Vec3::Constant(shape.radius);
  }
  *lo = X_WS.p - half;
  *hi = X_WS.p + half;
}

// Height of the part of cell (i, j) that borders the column next to it: a blocky cell's top, or
// the lower vertex of a smooth cell's shared edge (dx, dy: direction from the column).
double NeighbourEdgeHeight(const terrains::Heightfield& terrain, int i, int j, int dx, int dy) {
  if (terrain.CellMode(i, j) == terrains::Interpolation::kBlocky) return terrain.VertexHeight(i, j);
  // The shared edge of the neighbour lies on its side facing the column (-dx, -dy).
  const int ex = dx > 0 ? i : i + 1, ey = dy > 0 ? j : j + 1;
  if (dx != 0) return std::min(terrain.VertexHeight(ex, j), terrain.VertexHeight(ex, j + 1));
  return std::min(terrain.VertexHeight(i, ey), terrain.VertexHeight(i + 1, ey));
}

// Bit mask of the internal walls of blocky cell (i, j) with top `top`. Beyond the grid the
// terrain continues the edge value, so walls on the grid border are internal.
unsigned InternalWalls(const terrains::Heightfield& terrain, int i, int j, double top) {
  unsigned walls = 0;
  const int last_i = terrain.num_cells_x() - 1, last_j = terrain.num_cells_y() - 1;
  if (i == last_i || NeighbourEdgeHeight(terrain, i + 1, j, 1, 0) >= top) walls |= kWallPlusX;
  if (i == 0 || NeighbourEdgeHeight(terrain, i - 1, j, -1, 0) >= top) walls |= kWallMinusX;
  if (j == last_j || NeighbourEdgeHeight(terrain, i, j + 1, 0, 1) >= top) walls |= kWallPlusY;
  if (j == 0 || NeighbourEdgeHeight(terrain, i, j - 1, 0, -1) >= top) walls |= kWallMinusY;
  return walls;
}

// Support value h_T(n) = max over the piece of n . x (m).
double PieceSupport(const fcl_adapter::TerrainPiece& piece, const Vec3& n) {
  if (!piece.is_box) {
    return std::max({n.dot(ToVec3(piece.a)), n.dot(ToVec3(piece.b)), n.dot(ToVec3(piece.c))});
  }
  return n.dot(ToVec3(piece.center)) + n.cwiseAbs().dot(ToVec3(piece.half_extents));
}

// Whether point q (on the piece's support plane) lies on the piece, up to kInsideTolerance.
bool OnPiece(const fcl_adapter::TerrainPiece& piece, const Vec3& q) {
  if (piece.is_box) {
    return ((q - ToVec3(piece.center)).cwiseAbs() - ToVec3(piece.half_extents)).maxCoeff() <=
           kInsideTolerance;
  }
  // Barycentric coordinates in the xy plane (terrain triangles are never vertical).
  const double dx = piece.b[0] - piece.a[0], dy = piece.b[1] - piece.a[1];
  const double ex = piece.c[0] - piece.a[0], ey = piece.c[1] - piece.a[1];
  const double wx = q.x() - piece.a[0], wy = q.y() - piece.a[1];
  const double den = dx * ey - dy * ex;
  const double u = (wx * ey - wy * ex) / den;
  const double v = (dx * wy - dy * wx) / den;
  return u >= -kInsideTolerance && v >= -kInsideTolerance && u + v <= 1.0 + kInsideTolerance;
}

// Smallest value of n . x over the box (m).
double BoxSupportMin(const CollisionShape& box, const Transform& X_WS, const Vec3& n) {
  return n.dot(X_WS.p) - (X_WS.R.transpose() * n).cwiseAbs().dot(box.half_extents);
}

// The contact normal for a piece into *n: a triangle's upward face normal; for a column, the
// separating axis of least overlap with the box among FCL's normal, the top and the four walls
// (h_T(a) - min over the box of a . x; the least overlap is the penetration depth, or minus
// the gap). Internal walls (shared with a column at least as high) and FCL normals pointing
// through them or downwards are not contact normals: if one of them has the least overlap, the
// box is near the column only through the solid terrain next to it, and there is no contact
// (returns false); otherwise the least-overlap admissible axis wins.
bool PieceNormal(const fcl_adapter::TerrainPiece& piece, unsigned walls, const Vec3& n_fcl,
                 const CollisionShape& box, const Transform& X_WS, Vec3* n) {
  if (!piece.is_box) {
    *n = (ToVec3(piece.b) - ToVec3(piece.a)).cross(ToVec3(piece.c) - ToVec3(piece.a));
    if (n->z() < 0.0) *n = -*n;
    n->normalize();
    return true;
  }
  const bool fcl_admissible = n_fcl.z() >= -kFeatureTolerance &&
                              !((n_fcl.x() > kFeatureTolerance && (walls & kWallPlusX)) ||
                                (n_fcl.x() < -kFeatureTolerance && (walls & kWallMinusX)) ||
                                (n_fcl.y() > kFeatureTolerance && (walls & kWallPlusY)) ||
                                (n_fcl.y() < -kFeatureTolerance && (walls & kWallMinusY)));
  const std::array<Vec3, 6> axes = {n_fcl,          Vec3::UnitZ(), Vec3::UnitX(),
                                    -Vec3::UnitX(), Vec3::UnitY(), -Vec3::UnitY()};
  const std::array<bool, 6> admissible = {fcl_admissible,        true,
                                          !(walls & kWallPlusX), !(walls & kWallMinusX),
                                          !(walls & kWallPlusY), !(walls & kWallMinusY)};
  double best_any = std::numeric_limits<double>::infinity();
  double best_admissible = std::numeric_limits<double>::infinity();
  bool least_is_admissible = false;
  for (int k = 0; k < 6; ++k) {
    const double overlap = PieceSupport(piece, axes[k]) - BoxSupportMin(box, X_WS, axes[k]);
    if (overlap < best_any) {
      best_any = overlap;
      least_is_admissible = admissible[k];
    }
    if (admissible[k] && overlap < best_admissible) {
      best_admissible = overlap;
      *n = axes[k];
    }
  }
  // A tie between an internal wall and an admissible axis goes to the admissible one.
  return least_is_admissible || best_admissible <= best_any + kFeatureTolerance;
}

// The point of the piece nearest to p (m): clamped into a box, or into a triangle in xy.
Vec3 ClampToPiece(const fcl_adapter::TerrainPiece& piece, const Vec3& p) {
  if (piece.is_box) {
    const Vec3 c = ToVec3(piece.center), h = ToVec3(piece.half_extents);
    return p.cwiseMax(c - h).cwiseMin(c + h);
  }
  if (OnPiece(piece, p)) return p;
  const std::array<Vec3, 3> v = {ToVec3(piece.a), ToVec3(piece.b), ToVec3(piece.c)};
  Vec3 best = v[0];
  double best_d2 = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    const Vec3& a = v[k];
    const Vec3 e = v[(k + 1) % 3] - a;
    const double t =
        std::clamp((p - a).head<2>().dot(e.head<2>()) / e.head<2>().squaredNorm(), 0.0, 1.0);
    const Vec3 q = a + t * e;
    const double d2 = (p - q).head<2>().squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = q;
    }
  }
  return best;
}

// The point of the box's support feature along -n (its deepest face, edge or vertex) nearest to
// p_W, in W.
Vec3 DeepestPointNear(const CollisionShape& box, const Transform& X_WS, const Vec3& n,
                      const Vec3& p_W) {
  const Vec3 d_S = -(X_WS.R.transpose() * n);  // support direction, in S
  const Vec3 p_S = X_WS.R.transpose() * (p_W - X_WS.p);
  Vec3 x_S;
  for (int k = 0; k < 3; ++k) {
    const double h = box.half_extents[k];
    x_S[k] =
        std::abs(d_S[k]) > kFeatureTolerance ? std::copysign(h, d_S[k]) : std::clamp(p_S[k], -h, h);
  }
  return X_WS.ActPoint(x_S);
}

// Adds a candidate, merging it with one closer than kMergeDistance (the deeper stays). When full,
// it replaces the shallowest candidate that is not a box corner if it is a corner or deeper: a
// box has 8 corners, so they always survive.
void AddCandidate(const BodyCollisionWorkspace::Candidate& c, BodyCollisionWorkspace* ws) {
  auto& cands = ws->candidates;
  for (int k = 0; k < ws->num_candidates; ++k) {
    if ((cands[k].p_W - c.p_W).squaredNorm() < kMergeDistance * kMergeDistance) {
      if (c.depth > cands[k].depth) cands[k] = c;
      return;
    }
  }
  if (ws->num_candidates < BodyCollisionWorkspace::kMaxCandidates) {
    cands[ws->num_candidates++] = c;
    return;
  }
  int shallowest = -1;
  for (int k = 0; k < ws->num_candidates; ++k) {
    if (!cands[k].is_vertex && (shallowest < 0 || cands[k].depth < cands[shallowest].depth)) {
      shallowest = k;
    }
  }
  if (shallowest >= 0 && (c.is_vertex || c.depth > cands[shallowest].depth)) {
    cands[shallowest] = c;
  }
}

// Turns FCL's contacts of a box with the current batch of pieces into candidates.
void CollideBatch(const CollisionShape& box, int shape_index, const Transform& X_WS, int num_pieces,
                  double margin, BodyCollisionWorkspace* ws) {
  double R_WS[9], p_WS[3];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R_WS[3 * r + c] = X_WS.R(r, c);
  }
  ToArray(X_WS.p, p_WS);
  const int num_raw = fcl_adapter::Collide(
      ws->scene.get(), shape_index, R_WS, p_WS,
      std::span<const fcl_adapter::TerrainPiece>(ws->pieces.data(), num_pieces), ws->raw);

  std::array<Vec3, 8> corners;
  for (int k = 0; k < 8; ++k) {
    const Vec3 signs((k & 1) ? 1.0 : -1.0, (k & 2) ? 1.0 : -1.0, (k & 4) ? 1.0 : -1.0);
    corners[k] = X_WS.ActPoint(signs.cwiseProduct(box.half_extents));
  }

  for (int r = 0; r < num_raw; ++r) {
    const fcl_adapter::RawContact& raw = ws->raw[r];
    const fcl_adapter::TerrainPiece& piece = ws->pieces[raw.piece];
    Vec3 n;
    if (!PieceNormal(piece, ws->piece_walls[raw.piece], ToVec3(raw.n_W), box, X_WS, &n)) {
      continue;
    }
    const double h = PieceSupport(piece, n);
    // Corners within the margin whose projection lies on the piece.
    for (const Vec3& p : corners) {
      const double depth = h - n.dot(p);
      if (depth > -margin && OnPiece(piece, p + depth * n)) AddCandidate({p, n, depth, true}, ws);
    }
    // The deepest point nearest FCL's contact (moved onto the piece): covers a piece under the
    // middle of a face or edge.
    const Vec3 p = DeepestPointNear(box, X_WS, n, ClampToPiece(piece, ToVec3(raw.pos)));
    const double depth = h - n.dot(p);
    if (depth > -margin && OnPiece(piece, p + depth * n)) {
      AddCandidate({p, n, depth, false}, ws);
    }
  }
}

// Appends at most kMaxContactsPerShape of the shape's candidates, chosen for a large support
// polygon (as Bullet's contact-cache reduction): the deepest (ties: the farthest from the
// candidates' centroid), the farthest from it, the one spanning the largest triangle with both,
// the one spanning the largest quadrilateral with the three; ties in area go to the point
// farthest from those chosen.
void EmitContacts(const CollisionShape& shape, int shape_index, BodyCollisionWorkspace* ws,
                  ContactSet* contacts) {
  const auto& cands = ws->candidates;
  const int n = ws->num_candidates;
  if (n == 0) return;
  constexpr double kDepthTie = 1e-6;  // m
  constexpr double kAreaTie = 1e-8;   // m^2
  Vec3 centroid = Vec3::Zero();
  double max_depth = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < n; ++k) {
    centroid += cands[k].p_W / n;
    max_depth = std::max(max_depth, cands[k].depth);
  }
  std::array<int, kMaxContactsPerShape> chosen;
  int num_chosen = 0;
  auto is_chosen = [&](int k) {
    return std::find(chosen.begin(), chosen.begin() + num_chosen, k) != chosen.begin() + num_chosen;
  };
  auto min_dist2 = [&](int k) {
    double d = std::numeric_limits<double>::infinity();
    for (int m = 0; m < num_chosen; ++m) {
      d = std::min(d, (cands[k].p_W - cands[chosen[m]].p_W).squaredNorm());
    }
    return d;
  };
  // Area of the polygon the chosen points span with candidate k (0 for fewer than 2 chosen).
  auto area_with = [&](int k) {
    const Vec3& p = cands[k].p_W;
    if (num_chosen < 2) return 0.0;
    const Vec3& a = cands[chosen[0]].p_W;
    const Vec3& b = cands[chosen[1]].p_W;
    if (num_chosen == 2) return 0.5 * (b - a).cross(p - a).norm();
    // Four points: the largest of the three quadrilaterals, 1/2 |diagonal x diagonal|.
    const Vec3& c = cands[chosen[2]].p_W;
    return 0.5 * std::max({(c - a).cross(p - b).norm(), (p - a).cross(c - b).norm(),
                           (b - a).cross(c - p).norm()});
  };
  for (int k = 0; k < n; ++k) {  // the deepest
    if (cands[k].depth < max_depth - kDepthTie) continue;
    if (num_chosen == 0 ||
        (cands[k].p_W - centroid).squaredNorm() > (cands[chosen[0]].p_W - centroid).squaredNorm()) {
      chosen[0] = k;
      num_chosen = 1;
    }
  }
  while (num_chosen < std::min(n, kMaxContactsPerShape)) {
    int best = -1;
    double best_area = 0.0, best_dist2 = 0.0;
    for (int k = 0; k < n; ++k) {
      if (is_chosen(k)) continue;
      const double area = area_with(k), dist2 = min_dist2(k);
      if (best < 0 || area > best_area + kAreaTie ||
          (area > best_area - kAreaTie && dist2 > best_dist2)) {
        best = k;
        best_area = area;
        best_dist2 = dist2;
      }
    }
    chosen[num_chosen++] = best;
  }
  for (int m = 0; m < num_chosen; ++m) {
    const BodyCollisionWorkspace::Candidate& cand = cands[chosen[m]];
    Contact c;
    c.body = shape.body;
    c.leg = -1;
    c.shape = shape_index;
    c.p_W = cand.p_W;
    c.n_W = cand.n_W;
    c.depth = cand.depth;
    contacts->Add(c);
  }
}

// ---- Capsules: the analytic path. ----

// A capsule's segment p(t) = a + t (b - a), t in [0, 1], against the terrain: g(t) = d(p(t)) - r
// with d the signed distance of NearestTerrainPoint and, from its outward normal n, the exact
// derivative g'(t) = n . (b - a) (the gradient of a signed distance is the unit normal of the
// nearest point).
struct CapsuleSample {
  double t = 0.0;
  double g = 0.0;   // gap (m), < 0 overlapping
  double dg = 0.0;  // dg/dt (m)
  Vec3 n_W = Vec3::UnitZ();
};

struct CapsuleSegment {
  const terrains::Heightfield* terrain;
  Vec3 a;               // t = 0 end, in W (m)
  Vec3 ab;              // b - a (m)
  double radius;        // m
  double max_distance;  // NearestTerrainPoint's search radius (m)

  CapsuleSample At(double t) const {
    const TerrainProximity prox = NearestTerrainPoint(*terrain, a + t * ab, max_distance);
    return {t, prox.distance - radius, prox.n_W.dot(ab), prox.n_W};
  }
};

// Sampling of a capsule's segment: at most this many intervals (only a capsule far thinner than
// any robot's would need more).
constexpr int kMaxCapsuleIntervals = 1024;
// A derivative |g'(t)| below this (m per unit t) counts as level: a capsule lying parallel to a
// plane has no interior minimum (its two ends carry its contacts).
constexpr double kLevelSlope = 1e-9;
// Refinement of a bracketed minimum: at most this many evaluations, stopping once the
// first-order bound |g'| (bracket width) on the gap error falls below kRefineTolerance (m).
constexpr int kMaxRefineIterations = 12;
constexpr double kRefineTolerance = 1e-9;
// An interior minimum with |n . axis| up to this is a smooth one: its sphere point p(t) - r n
// lies on the capsule's surface (to r (1 - cos) < 1e-10 m).
constexpr double kExposedAxial = 1e-4;
// Contact points closer than this along the segment merge, the deeper kept (m).
constexpr double kCapsuleMergeLength = 0.02;
// Local minima of one capsule kept (the shallowest dropped beyond), and contact candidates.
constexpr int kMaxCapsuleMinima = 16;
constexpr int kMaxCapsulePoints = kMaxCapsuleMinima + 2;
// The segment is culled against terrain.MaxHeight in chunks of this many sample intervals. One
// interval per chunk: the tightest cull, which skips most samples of a shank whose lower end is
// near the ground (measured on rough terrain under random PD targets: 14% fewer ns per step than
// chunks of 4; no change on flat ground).
constexpr int kChunkIntervals = 1;
// A sample interval that may hide a minimum is bisected at most this many times.
constexpr int kMaxSplits = 3;

// The minimum of g in [lo.t, hi.t], where g'(lo) < 0 < g'(hi): Illinois-type regula falsi on g'
// (superlinear at a smooth minimum; a kink of g, where g' jumps, is a root of g' as well), the
// best sample seen returned.
CapsuleSample RefineMinimum(const CapsuleSegment& seg, CapsuleSample lo, CapsuleSample hi) {
  CapsuleSample best = lo.g <= hi.g ? lo : hi;
  double dlo = lo.dg, dhi = hi.dg;  // derivatives as used by the secant (Illinois-halved)
  int side = 0;                     // which end the last iteration moved: -1 lo, +1 hi
  for (int it = 0; it < kMaxRefineIterations; ++it) {
    const double w = hi.t - lo.t;
    double t = lo.t - dlo * w / (dhi - dlo);
    // Keep the point strictly inside the bracket (a secant point at an end would not shrink it).
    t = std::clamp(t, lo.t + 1e-3 * w, hi.t - 1e-3 * w);
    const CapsuleSample s = seg.At(t);
    if (s.g < best.g) best = s;
    if (std::abs(s.dg) * w < kRefineTolerance) break;
    if (s.dg < 0.0) {
      lo = s;
      dlo = s.dg;
      if (side == -1) dhi *= 0.5;
      side = -1;
    } else {
      hi = s;
      dhi = s.dg;
      if (side == +1) dlo *= 0.5;
      side = +1;
    }
  }
  return best;
}

// Whether g may have a local minimum below `margin` strictly inside the sample interval
// [lo, hi] although g' has the same sign at both ends: g can reach below margin there (g is
// 1-Lipschitz in space) and the cubic Hermite interpolant of g, g' at the ends has a stationary
// point inside (a bump narrower than the sample spacing, e.g. over a crease of the terrain).
bool MayHideMinimum(const CapsuleSample& lo, const CapsuleSample& hi, double length,
                    double margin) {
  const double w = hi.t - lo.t;
  if (!((lo.dg < -kLevelSlope && hi.dg < -kLevelSlope) ||
        (lo.dg > kLevelSlope && hi.dg > kLevelSlope))) {
    return false;
  }
  if (0.5 * (lo.g + hi.g - w * length) >= margin) return false;
  // Hermite derivative on s in [0, 1]: A s^2 + B s + C.
  const double dp = lo.g - hi.g, m0 = lo.dg * w, m1 = hi.dg * w;
  const double a = 6.0 * dp + 3.0 * (m0 + m1), b = -6.0 * dp - 4.0 * m0 - 2.0 * m1;
  const double sign = m0 < 0.0 ? -1.0 : 1.0;
  if (!(sign * a > 0.0)) return false;  // its extremum must be a turn back towards 0
  const double s = -b / (2.0 * a);
  return s > 0.0 && s < 1.0 && sign * (m0 - b * b / (4.0 * a)) < 0.0;
}

// The scan for local minima of g: samples are fed in order of t; a minimum lies between the
// last sample where g descends and the next where it rises (level samples in between are part
// of the same valley) and is refined there. Intervals that may hide a minimum (MayHideMinimum)
// are bisected, up to kMaxSplits times.
struct MinimumScan {
  const CapsuleSegment& seg;
  double length;  // of the segment (m)
  double margin;  // m
  bool descending = false;
  CapsuleSample last_descending;
  std::array<CapsuleSample, kMaxCapsuleMinima> minima;  // refined, the deepest kept
  int num_minima = 0;

  void Feed(const CapsuleSample& s) {
    if (s.dg < -kLevelSlope) {
      last_descending = s;
      descending = true;
    } else if (s.dg > kLevelSlope && descending) {
      descending = false;
      const CapsuleSample m = RefineMinimum(seg, last_descending, s);
      if (!(m.g < margin)) return;
      if (num_minima < kMaxCapsuleMinima) {
        minima[num_minima++] = m;
        return;
      }
      CapsuleSample* shallowest = &minima[0];
      for (CapsuleSample& other : minima) {
        if (other.g > shallowest->g) shallowest = &other;
      }
      if (m.g < shallowest->g) *shallowest = m;
    }
  }

  // Feeds the samples of (lo, hi], hi last.
  void Interval(const CapsuleSample& lo, const CapsuleSample& hi, int splits) {
    if (splits > 0 && MayHideMinimum(lo, hi, length, margin)) {
      const CapsuleSample mid = seg.At(0.5 * (lo.t + hi.t));
      Interval(lo, mid, splits - 1);
      Interval(mid, hi, splits - 1);
      return;
    }
    Feed(hi);
  }
};

// A contact candidate of a capsule.
struct CapsulePoint {
  double t = 0.0;      // along the segment
  double depth = 0.0;  // m, > 0 overlapping
  Vec3 p_W = Vec3::Zero();
  Vec3 n_W = Vec3::UnitZ();
};

// Appends the capsule's contacts: every local minimum of g along the segment with g < margin,
// and the ends (so a capsule lying on flat ground rests on both), at most kMaxContactsPerShape,
// the deepest first, points within kCapsuleMergeLength along the segment merged.
void CollideCapsule(const CollisionShape& shape, int shape_index, const Transform& X_WS,
                    double margin, const terrains::Heightfield& terrain, ContactSet* contacts) {
  const double r = shape.radius;
  const double length = 2.0 * shape.half_length;
  const Vec3 axis = X_WS.R.col(2);
  CapsuleSegment seg{&terrain, X_WS.p - shape.half_length * axis, length * axis, r, 0.0};
  // Sample spacing no coarser than a quarter cell or the radius; an even number of intervals, so
  // the middle is a sample too.
  const double spacing = std::min(0.25 * terrain.cell_size(), r);
  int intervals = kMaxCapsuleIntervals;
  if (length < spacing * kMaxCapsuleIntervals) {
    intervals = std::max(2, static_cast<int>(std::ceil(length / spacing)));
    intervals += intervals % 2;
  }
  // Searching one sample spacing beyond the detection range keeps the samples next to any
  // minimum within it exact (the signed distance is 1-Lipschitz).
  seg.max_distance = r + margin + length / intervals;

  std::array<CapsulePoint, kMaxCapsulePoints> points;
  int num_points = 0;
  const auto add_point = [&](const CapsulePoint& p) {
    if (!(p.depth > -margin)) return;  // also drops non-finite depths
    points[num_points++] = p;
  };
  // The contact of the sphere at p(t): its deepest point along -n, p(t) - r n, when that lies on
  // the capsule's surface (n . axis = 0, as at a smooth interior minimum, or an end with n
  // pointing outwards along the axis). Otherwise (an end where g descends into the segment, or a
  // kink of g with the axis inside the terrain) that point is inside the capsule, and the contact
  // is the point of the cross-section circle at t deepest along -n, at its depth below the
  // tangent plane at p(t)'s nearest terrain point (exact on a plane); an end's is kept only while
  // n points into the capsule (n . (centre - point) > 0: the capsule lies nearly level there).
  const auto add_sample = [&](const CapsuleSample& m) {
    const Vec3 p_t = seg.a + m.t * seg.ab;
    const double n_axial = m.n_W.dot(axis);
    const bool exposed = m.t == 0.0   ? n_axial >= 0.0
                         : m.t == 1.0 ? n_axial <= 0.0
                                      : std::abs(n_axial) <= kExposedAxial;
    if (exposed) {
      add_point({m.t, -m.g, p_t - r * m.n_W, m.n_W});
      return;
    }
    const double rim = std::sqrt(std::max(0.0, 1.0 - n_axial * n_axial));  // n . radial
    if (!(rim > 0.0)) return;
    if ((m.t == 0.0 || m.t == 1.0) && r * rim + (0.5 - m.t) * m.dg <= 0.0) return;
    add_point({m.t, -m.g - r * (1.0 - rim), p_t - (r / rim) * (m.n_W - n_axial * axis), m.n_W});
  };

  // Scan, chunk by chunk of kChunkIntervals sample intervals: a chunk whose swept spheres' AABB
  // is clear of the terrain by the margin (terrain.MaxHeight, as the shape's cull) holds no
  // contact and is not sampled (most of an upright shank). Then the minima and the ends (if
  // sampled) become contact candidates.
  if (!X_WS.p.allFinite() || !axis.allFinite()) return;
  MinimumScan scan{seg, length, margin, false, CapsuleSample{}, {}, 0};
  CapsuleSample previous;
  bool have_previous = false;
  const auto t_at = [&](int k) {
    return k == intervals ? 1.0 : static_cast<double>(k) / intervals;
  };
  for (int c0 = 0; c0 < intervals; c0 += kChunkIntervals) {
    const int c1 = std::min(intervals, c0 + kChunkIntervals);
    const Vec3 p0 = seg.a + t_at(c0) * seg.ab, p1 = seg.a + t_at(c1) * seg.ab;
    const Vec3 lo = p0.cwiseMin(p1).array() - (r + margin);  // xy: grown by the margin
    const Vec3 hi = p0.cwiseMax(p1).array() + (r + margin);
    if (std::min(p0.z(), p1.z()) - r > terrain.MaxHeight(lo.x(), lo.y(), hi.x(), hi.y()) + margin) {
      have_previous = false;
      scan.descending = false;
      continue;
    }
    for (int k = have_previous ? c0 + 1 : c0; k <= c1; ++k) {
      const CapsuleSample s = seg.At(t_at(k));
      if (have_previous) {
        scan.Interval(previous, s, kMaxSplits);
      } else {
        scan.Feed(s);
      }
      if (k == 0 || k == intervals) add_sample(s);  // an end
      previous = s;
      have_previous = true;
    }
  }
  for (int k = 0; k < scan.num_minima; ++k) add_sample(scan.minima[k]);

  // Deepest first, merged along the segment.
  std::array<int, kMaxContactsPerShape> chosen;
  int num_chosen = 0;
  while (num_chosen < kMaxContactsPerShape) {
    int best = -1;
    for (int k = 0; k < num_points; ++k) {
      bool near_chosen = false;
      for (int c = 0; c < num_chosen && !near_chosen; ++c) {
        near_chosen = std::abs(points[k].t - points[chosen[c]].t) * length < kCapsuleMergeLength;
      }
      if (!near_chosen && (best < 0 || points[k].depth > points[best].depth)) best = k;
    }
    if (best < 0) break;
    chosen[num_chosen++] = best;
    Contact c;
    c.body = shape.body;
    c.leg = -1;
    c.shape = shape_index;
    c.p_W = points[best].p_W;
    c.n_W = points[best].n_W;
    c.depth = points[best].depth;
    contacts->Add(c);
  }
}

}  // namespace

BodyCollisionWorkspace::BodyCollisionWorkspace(const Model& model)
    : num_shapes(static_cast<int>(model.collision_shapes.size())),
      pieces(kPieceBatch),
      raw(4 * kPieceBatch) {
  std::vector<fcl_adapter::ShapeGeometry> shapes;
  for (const CollisionShape& s : model.collision_shapes) shapes.push_back(ToPlain(s));
  scene = fcl_adapter::MakeScene(shapes, model.options.contact_margin + kMaxSpeculativeTravel);
}

void CollideBodies(const Model& model, const terrains::Heightfield& terrain, const Data& data,
                   BodyCollisionWorkspace* ws, ContactSet* contacts) {
  const double cs = terrain.cell_size();
  const double column_bottom = terrain.min_height() - kColumnDepth;
  for (int s = 0; s < ws->num_shapes; ++s) {
    const CollisionShape& shape = model.collision_shapes[s];
    const Transform X_WS = data.X_WB[shape.body] * shape.X_BS;
    // Speculative margin: how far any point of the shape can travel in this step (with headroom
    // for the step's acceleration), bounded by the growth of the FCL shapes.
    const Motion& v_b = data.v_body[shape.body];
    const double extent = shape.type == CollisionShape::Type::kBox
                              ? shape.half_extents.norm()
                              : shape.half_length + shape.radius;
    const double speed = (v_b.lin + v_b.ang.cross(shape.X_BS.p)).norm() + v_b.ang.norm() * extent;
    const double margin = model.options.contact_margin +
                          std::min(kMaxSpeculativeTravel, 1.5 * model.options.dt * speed);
    Vec3 lo, hi;
    WorldAabb(shape, X_WS, &lo, &hi);
    lo.head<2>().array() -= margin;
    hi.head<2>().array() += margin;
    // Cull by the exact terrain maximum under the footprint.
    if (lo.z() > terrain.MaxHeight(lo.x(), lo.y(), hi.x(), hi.y()) + margin) continue;

    if (shape.type == CollisionShape::Type::kCapsule) {
      CollideCapsule(shape, s, X_WS, margin, terrain, contacts);
      continue;
    }

    // Boxes 1-3 (file comment): pieces of the cells that reach the box, in batches through FCL.
    ws->num_candidates = 0;
    int num_pieces = 0;
    const double z_reach = lo.z() - margin;
    // Cells under the footprint, including virtual cells beyond the grid's edge: their vertex
    // heights clamp to the edge (VertexHeight, CellMode clamp), so the border continues the
    // edge as Height() does.
    const Eigen::Vector2d o = terrain.origin();
    const int i0 = static_cast<int>(std::floor((lo.x() - o.x()) / cs));
    const int i1 = static_cast<int>(std::floor((hi.x() - o.x()) / cs));
    const int j0 = static_cast<int>(std::floor((lo.y() - o.y()) / cs));
    const int j1 = static_cast<int>(std::floor((hi.y() - o.y()) / cs));
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const Eigen::Vector2d v = terrain.VertexPosition(i, j);
        if (terrain.CellMode(i, j) == terrains::Interpolation::kBlocky) {
          const double top = terrain.VertexHeight(i, j);
          if (top < z_reach) continue;
          fcl_adapter::TerrainPiece& piece = ws->pieces[num_pieces];
          piece.is_box = true;
          ToArray(Vec3(v.x() + 0.5 * cs, v.y() + 0.5 * cs, 0.5 * (top + column_bottom)),
                  piece.center);
          ToArray(Vec3(0.5 * cs, 0.5 * cs, 0.5 * (top - column_bottom)), piece.half_extents);
          ws->piece_walls[num_pieces++] = InternalWalls(terrain, i, j, top);
        } else {
          const Vec3 p00(v.x(), v.y(), terrain.VertexHeight(i, j));
          const Vec3 p10(v.x() + cs, v.y(), terrain.VertexHeight(i + 1, j));
          const Vec3 p01(v.x(), v.y() + cs, terrain.VertexHeight(i, j + 1));
          const Vec3 p11(v.x() + cs, v.y() + cs, terrain.VertexHeight(i + 1, j + 1));
          if (std::max({p00.z(), p10.z(), p01.z(), p11.z()}) < z_reach) continue;
          for (const Vec3* corner : {&p10, &p01}) {
            fcl_adapter::TerrainPiece& piece = ws->pieces[num_pieces];
            piece.is_box = false;
            ToArray(p00, piece.a);
            ToArray(*corner, piece.b);
            ToArray(p11, piece.c);
            ws->piece_walls[num_pieces++] = 0;
          }
        }
        if (num_pieces > BodyCollisionWorkspace::kPieceBatch - 2) {
          CollideBatch(shape, s, X_WS, num_pieces, margin, ws);
          num_pieces = 0;
        }
      }
    }
    if (num_pieces > 0) CollideBatch(shape, s, X_WS, num_pieces, margin, ws);

    // 4. At most kMaxContactsPerShape, spread.
    EmitContacts(shape, s, ws, contacts);
  }
}

}  // namespace springbok::engine
