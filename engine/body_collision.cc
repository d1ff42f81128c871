#include "engine/body_collision.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <span>
#include <utility>

#include "engine/foot_collision.h"

namespace springbok::engine {
namespace {

// ---- Boxes: the analytic path (file comment). ----

// Candidates closer than this with normals within ~25 degrees merge into one (m; cosine).
constexpr double kMergeDistance = 1e-3;
constexpr double kMergeNormalCos = 0.9;
// Box points against the terrain are sampled along the box's edges no coarser than this fraction
// of a cell or kMaxBoxSampleSpacing (m): between samples on one smooth patch the gap is smooth,
// and the terrain's creases and edges in between are the terrain features of step 2.
constexpr double kBoxSampleCells = 0.5;
constexpr double kMaxBoxSampleSpacing = 0.05;
// A box face is a contact face for a terrain feature when its inward normal n (the direction it
// pushes the box) points up (no overhangs: the terrain cannot pull the robot down) and
//   - for a ridge between smooth cells: lies within kConeSlackAngle of the ridge's normal cone;
//   - for a blocky column's top or vertical corner edge: does not point into the column, i.e. is
//     more than 45 degrees + kColumnSlackAngle away from the inward bisector of the edge's solid
//     quarter (at most 120 degrees from the outward bisector). A face lying on the edge, one
//     pushed against it from the side and one the edge pokes into from behind all qualify; a face
//     that would push the box through the column does not. (A 75-degree cone around the outward
//     bisector, as for ridges, left a base box pitched 50 degrees on a tread edge with no contact:
//     its corners inside the tread have their way out sideways, away from the box, so step 1 drops
//     them; the edge's least overlap was the box's back face, outside that cone; the box sank
//     6 cm. BodyCollisionTest.BoxPitchedOnATreadEdgeIsPushedOutThroughItsBackFace.)
constexpr double kConeSlackAngle = 0.5235987755982988;    // 30 deg
constexpr double kColumnSlackAngle = 0.2617993877991494;  // 15 deg
// A smooth cell edge is a ridge (a feature) where the slope across it drops by more than this.
constexpr double kRidgeSlope = 1e-3;
// A box point's contact normal n must have -n in the box's normal cone at the point (the point is
// the box's extreme along -n) up to this much per axis (a sine, ~17 degrees); otherwise (a corner
// inside a column next to its wall, whose shortest way out is sideways, away from the box) it is
// not the box's contact: the column's top edge against the box's face is (step 2).
constexpr double kBoxPointSlack = 0.3;
// A box point within this of a face plane (m) is on that face.
constexpr double kFaceTolerance = 1e-9;
// Overlaps (m) within this of the least count as equal when choosing a contact face.
constexpr double kOverlapTie = 1e-9;
// Candidate contacts of one box kept before the reduction (the shallowest non-corner dropped).
constexpr int kMaxBoxCandidates = 48;
// Beyond the kMaxContactsPerShape chosen for their support polygon, a box keeps up to this many
// more contacts whose normals differ from all chosen by more than ~25 degrees (a box wedged
// between two stepping stones touches a top and walls).
constexpr int kMaxExtraBoxContacts = 4;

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

struct BoxCandidate {
  Vec3 p_W;        // deepest robot point (m), in W
  Vec3 n_W;        // unit normal from the terrain into the robot, in W
  double depth;    // penetration along n_W (m), > 0 overlapping
  bool is_vertex;  // a box corner (kept first when the buffer is full)
};

struct BoxCandidates {
  std::array<BoxCandidate, kMaxBoxCandidates> items;
  int count = 0;
};

// Adds a candidate, merging it with one closer than kMergeDistance with a similar normal (the
// deeper stays). When full, it replaces the shallowest candidate that is not a box corner if it
// is a corner or deeper: a box has 8 corners, so they always survive.
void AddCandidate(const BoxCandidate& c, BoxCandidates* cands) {
  auto& items = cands->items;
  for (int k = 0; k < cands->count; ++k) {
    if ((items[k].p_W - c.p_W).squaredNorm() < kMergeDistance * kMergeDistance &&
        items[k].n_W.dot(c.n_W) > kMergeNormalCos) {
      if (c.depth > items[k].depth) items[k] = c;
      return;
    }
  }
  if (cands->count < kMaxBoxCandidates) {
    items[cands->count++] = c;
    return;
  }
  int shallowest = -1;
  for (int k = 0; k < cands->count; ++k) {
    if (!items[k].is_vertex && (shallowest < 0 || items[k].depth < items[shallowest].depth)) {
      shallowest = k;
    }
  }
  if (shallowest >= 0 && (c.is_vertex || c.depth > items[shallowest].depth)) {
    items[shallowest] = c;
  }
}

// Clips the segment a + t (b - a), t in [*t0, *t1], to the slab lo <= x_k <= hi of axis k;
// false if nothing is left.
bool ClipSlab(const Vec3& a, const Vec3& d, int k, double lo, double hi, double* t0, double* t1) {
  if (d[k] == 0.0) return a[k] >= lo && a[k] <= hi;
  double ta = (lo - a[k]) / d[k], tb = (hi - a[k]) / d[k];
  if (ta > tb) std::swap(ta, tb);
  *t0 = std::max(*t0, ta);
  *t1 = std::min(*t1, tb);
  return *t0 <= *t1;
}

// Step 2 of the file comment for one terrain feature segment a_S-b_S (in the box frame S, m),
// admits contact normals n with n . axis_S >= cos_admit (a ridge's cone plus kConeSlackAngle, a
// column edge's not-into-the-column range; see kColumnSlackAngle): the contact face of least
// overlap among the admissible ones, then the segment's extreme points on it within the face and
// the margin.
void SegmentAgainstBox(const Vec3& a_S, const Vec3& b_S, const Vec3& axis_S, double cos_admit,
                       const Vec3& half, double margin, const Transform& X_WS,
                       BoxCandidates* cands) {
  const Vec3 d = b_S - a_S;
  double t0 = 0.0, t1 = 1.0;
  for (int k = 0; k < 3; ++k) {
    if (!ClipSlab(a_S, d, k, -half[k] - margin, half[k] + margin, &t0, &t1)) return;
  }
  const Vec3 e0 = a_S + t0 * d, e1 = a_S + t1 * d;
  // Face (k, s): the box face x_k = s half_k, inward normal -s e_k (the contact normal, from the
  // terrain into the box); overlap = the segment's deepest point past it, max(half_k - s x_k).
  // The least overlap over all faces is the separating face (SAT on the box's axes); when it is
  // not admissible (it would push the box down, or into the column), the segment has no contact
  // of its own, unless an admissible face ties.
  // A contact normal n (box frame) is admissible if it lies in the feature's range and points up.
  const auto admissible = [&](const Vec3& n) {
    return n.dot(axis_S) >= cos_admit && (X_WS.R * n).z() >= -kFaceTolerance;
  };
  int face_k = -1;
  double face_s = 0.0, least = std::numeric_limits<double>::infinity();
  double least_any = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    for (const double s : {-1.0, 1.0}) {
      const double overlap = std::max(half[k] - s * e0[k], half[k] - s * e1[k]);
      least_any = std::min(least_any, overlap);
      if (!admissible(-s * Vec3::Unit(k))) continue;
      if (overlap < least) {
        least = overlap;
        face_k = k;
        face_s = s;
      }
    }
  }
  // The edge-edge axes L = dir x e_k, both signs: the segment against the box's edges along axis
  // k. Without them a box edge crossing a column's wall at an angle had no separating axis among
  // the candidates that was admissible (the least was the box's top face), so no contact: the
  // base sank 3.5 cm against an obstacle (BodyCollisionTest.BoxEdgeAcrossAColumnWallIsPushedOut).
  // Such a contact's point is the box edge's closest point to the segment, at depth = overlap.
  int edge_k = -1;
  Vec3 edge_n = Vec3::Zero();
  {
    const Vec3 dir = d.normalized();
    for (int k = 0; k < 3; ++k) {
      Vec3 L = dir.cross(Vec3::Unit(k));
      const double len = L.norm();
      if (len < 1e-3) continue;  // parallel to the box's edges: the face axes cover it
      L /= len;
      const double r = half.cwiseProduct(L.cwiseAbs()).sum();
      const double s0 = L.dot(e0), s1 = L.dot(e1);
      for (const double sg : {-1.0, 1.0}) {
        // Pushing the box along n = sg L separates it from the segment after this shift.
        const double overlap = sg > 0 ? std::max(s0, s1) + r : r - std::min(s0, s1);
        least_any = std::min(least_any, overlap);
        const Vec3 n = sg * L;
        if (!admissible(n)) continue;
        if (overlap < least) {
          least = overlap;
          face_k = -1;
          edge_k = k;
          edge_n = n;
        }
      }
    }
  }
  if ((face_k < 0 && edge_k < 0) || least > least_any + kOverlapTie || !(least > -margin)) return;
  if (edge_k >= 0) {
    // The box edge along axis edge_k extreme along -n, and its closest point to the segment.
    Vec3 c = Vec3::Zero();
    for (int j = 0; j < 3; ++j) c[j] = j == edge_k ? 0.0 : (edge_n[j] > 0.0 ? -half[j] : half[j]);
    const Vec3 u = Vec3::Unit(edge_k);
    const Vec3 seg = e1 - e0;
    // Closest points of c + s u (|s| <= half_k) and e0 + t seg (t in [0, 1]); not parallel.
    const double b = u.dot(seg), cc = seg.dot(seg);
    const Vec3 w = c - e0;
    const double dd = u.dot(w), e = seg.dot(w);
    const double den = cc - b * b;
    const double t = den > 1e-12 ? std::clamp((e - b * dd) / den, 0.0, 1.0) : 0.0;
    const double sp = std::clamp(b * t - dd, -half[edge_k], half[edge_k]);
    const Vec3 p_box = c + sp * u;
    const Vec3 n_W = X_WS.R * edge_n;
    AddCandidate({X_WS.ActPoint(p_box), n_W, least, false}, cands);
    return;
  }
  // The part of the segment over the face itself (its other coordinates within the box).
  for (int k = 0; k < 3; ++k) {
    if (k != face_k && !ClipSlab(a_S, d, k, -half[k], half[k], &t0, &t1)) return;
  }
  const Vec3 n_W = X_WS.R.col(face_k) * -face_s;
  for (const double t : {t0, t1}) {
    const Vec3 e = a_S + t * d;
    const double depth = half[face_k] - face_s * e[face_k];
    if (!(depth > -margin)) continue;
    AddCandidate({X_WS.ActPoint(e) - depth * n_W, n_W, depth, false}, cands);
  }
}

// Appends at most kMaxContactsPerShape of the shape's candidates, chosen for a large support
// polygon (as Bullet's contact-cache reduction): the deepest (ties: the farthest from the
// candidates' centroid), the farthest from it, the one spanning the largest triangle with both,
// the one spanning the largest quadrilateral with the three; ties in area go to the point
// farthest from those chosen. Then up to kMaxExtraBoxContacts more, the deepest first, whose
// normals differ from those of all chosen (a box against a wall and a top).
void EmitContacts(const CollisionShape& shape, int shape_index, const BoxCandidates& candidates,
                  ContactSet* contacts) {
  const auto& cands = candidates.items;
  const int n = candidates.count;
  if (n == 0) return;
  constexpr double kDepthTie = 1e-6;  // m
  constexpr double kAreaTie = 1e-8;   // m^2
  // Touching: a candidate this close counts with the overlapping ones (m). A face resting on stone
  // edges after the position correction has its points along the edges at gaps up to some 1e-5 m;
  // taken for gaps, the polygon went to speculative points centimetres off the edges, the line
  // was held at one end only, and the box rotated about it 1.7 cm into the stones within two
  // steps (BodyCollisionTest.BoxFaceTouchingStoneEdgesIsHeldAtBothEndsOfTheLine).
  constexpr double kTouchingGap = 5e-4;
  Vec3 centroid = Vec3::Zero();
  double max_depth = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < n; ++k) {
    centroid += cands[k].p_W / n;
    max_depth = std::max(max_depth, cands[k].depth);
  }
  std::array<int, kMaxContactsPerShape + kMaxExtraBoxContacts> chosen;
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
  // The polygon from the overlapping candidates first, then from all: a box face resting across
  // stone edges has its overlapping points along the edges and gaps of centimetres beyond them,
  // and by area alone the gaps won (the box sank 2 cm at the edge's far end, unsupported).
  for (const bool overlapping_only : {true, false}) {
    while (num_chosen < std::min(n, kMaxContactsPerShape)) {
      int best = -1;
      double best_area = 0.0, best_dist2 = 0.0;
      for (int k = 0; k < n; ++k) {
        if (is_chosen(k) || (overlapping_only && !(cands[k].depth >= -kTouchingGap))) continue;
        const double area = area_with(k), dist2 = min_dist2(k);
        if (best < 0 || area > best_area + kAreaTie ||
            (area > best_area - kAreaTie && dist2 > best_dist2)) {
          best = k;
          best_area = area;
          best_dist2 = dist2;
        }
      }
      if (best < 0) break;
      chosen[num_chosen++] = best;
    }
  }
  while (num_chosen < kMaxContactsPerShape + kMaxExtraBoxContacts) {
    int best = -1;
    for (int k = 0; k < n; ++k) {
      if (is_chosen(k) || (best >= 0 && cands[k].depth <= cands[best].depth)) continue;
      bool distinct = true;
      for (int m = 0; m < num_chosen && distinct; ++m) {
        distinct = cands[k].n_W.dot(cands[chosen[m]].n_W) <= kMergeNormalCos;
      }
      if (distinct) best = k;
    }
    if (best < 0) break;
    chosen[num_chosen++] = best;
  }
  for (int m = 0; m < num_chosen; ++m) {
    const BoxCandidate& cand = cands[chosen[m]];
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

// Appends the box's contacts (file comment, boxes): box points against the terrain, terrain
// features against the box, then the reduction. [lo, hi]: the box's world AABB, xy grown by the
// margin; z_top: the terrain's maximum over it.
void CollideBox(const CollisionShape& box, int shape_index, const Transform& X_WS, double margin,
                const Vec3& lo, const Vec3& hi, double z_top, const terrains::Heightfield& terrain,
                ContactSet* contacts) {
  if (!X_WS.p.allFinite() || !X_WS.R.allFinite()) return;
  BoxCandidates cands;
  const Vec3& half = box.half_extents;
  const double cs = terrain.cell_size();

  // 1. Box points: the corners and samples along the edges, each with the nearest terrain point
  // (its signed distance and the outward normal there), culled by the terrain's maximum near it.
  const Mat3 R_SW = X_WS.R.transpose();
  const auto to_S = [&](const Vec3& p_W) -> Vec3 { return R_SW * (p_W - X_WS.p); };
  // Whether -n_W lies in the box's normal cone at p_S (up to kBoxPointSlack per axis).
  const auto admissible = [&](const Vec3& p_S, const Vec3& n_W) {
    const Vec3 n_S = R_SW * n_W;
    for (int k = 0; k < 3; ++k) {
      if (std::abs(p_S[k]) >= half[k] - kFaceTolerance) {
        if (std::copysign(1.0, p_S[k]) * n_S[k] > kBoxPointSlack) return false;
      } else if (std::abs(n_S[k]) > kBoxPointSlack) {
        return false;
      }
    }
    return true;
  };
  std::array<Vec3, 8> corners;
  for (int k = 0; k < 8; ++k) {
    const Vec3 signs((k & 1) ? 1.0 : -1.0, (k & 2) ? 1.0 : -1.0, (k & 4) ? 1.0 : -1.0);
    corners[k] = X_WS.ActPoint(signs.cwiseProduct(half));
  }
  const auto test_point = [&](const Vec3& p, bool is_vertex) {
    if (p.z() - margin > z_top) return;
    if (p.z() - margin >
        terrain.MaxHeight(p.x() - margin, p.y() - margin, p.x() + margin, p.y() + margin)) {
      return;
    }
    const TerrainProximity prox = NearestTerrainPoint(terrain, p, margin);
    if (!(prox.distance < margin)) return;  // also drops a non-finite point
    if (!admissible(to_S(p), prox.n_W)) return;
    AddCandidate({p, prox.n_W, -prox.distance, is_vertex}, &cands);
  };
  for (const Vec3& c : corners) test_point(c, true);
  const double spacing = std::min(kBoxSampleCells * cs, kMaxBoxSampleSpacing);
  for (int k = 0; k < 8; ++k) {
    for (const int bit : {1, 2, 4}) {
      if (k & bit) continue;
      const Vec3& a = corners[k];
      const Vec3& b = corners[k | bit];
      if (std::min(a.z(), b.z()) - margin > z_top) continue;
      const int n = static_cast<int>(std::ceil((b - a).norm() / spacing));
      for (int m = 1; m < n; ++m) test_point(a + (static_cast<double>(m) / n) * (b - a), false);
    }
  }

  // 2. Terrain features against the box: the convex top edges of blocky columns (a lower
  // neighbour across them) and their convex vertical corner edges, and the ridges between smooth
  // cells (straight segments between vertices where the slope across drops). Cells under the
  // footprint, inside the grid (beyond it the border continues the edge cells: no new features).
  // A level terrain (a flat tile) has none: its cells were visited for nothing (a base box on the
  // ground, in the side-by-side MuJoCo run's flat case 4 % of the step's instructions).
  if (terrain.min_height() == terrain.max_height()) {
    EmitContacts(box, shape_index, cands, contacts);
    return;
  }
  const double z_reach = lo.z() - margin;
  const double cos_edge = std::cos(0.75 * std::numbers::pi - kColumnSlackAngle);
  const auto feature = [&](const Vec3& a_W, const Vec3& b_W, const Vec3& axis_W, double cos_admit) {
    if (std::max(a_W.z(), b_W.z()) < z_reach) return;
    SegmentAgainstBox(to_S(a_W), to_S(b_W), R_SW * axis_W, cos_admit, half, margin, X_WS, &cands);
  };
  const Eigen::Vector2d o = terrain.origin();
  const int last_i = terrain.num_cells_x() - 1, last_j = terrain.num_cells_y() - 1;
  const int i0 = std::max(0, static_cast<int>(std::floor((lo.x() - o.x()) / cs)));
  const int i1 = std::min(last_i, static_cast<int>(std::floor((hi.x() - o.x()) / cs)));
  const int j0 = std::max(0, static_cast<int>(std::floor((lo.y() - o.y()) / cs)));
  const int j1 = std::min(last_j, static_cast<int>(std::floor((hi.y() - o.y()) / cs)));
  const double inv_sqrt2 = 1.0 / std::sqrt(2.0);
  const Vec3 up = Vec3::UnitZ();
  const auto smooth = [&](int i, int j) {
    return terrain.CellMode(i, j) == terrains::Interpolation::kSmooth;
  };
  // The edge from vertex (i, j) one cell along x (along_x) or y, between two smooth cells, if it
  // is a ridge at either end; its cone spans the four patch normals at its ends.
  const auto smooth_edge = [&](int i, int j, bool along_x) {
    const int ai = along_x ? 1 : 0, aj = along_x ? 0 : 1;  // along the edge
    const int ci = along_x ? 0 : 1, cj = along_x ? 1 : 0;  // across it
    const double z0 = terrain.VertexHeight(i, j), z1 = terrain.VertexHeight(i + ai, j + aj);
    const double along = (z1 - z0) / cs;
    // The slopes across the edge before and after it at each end; the normals only for a ridge.
    std::array<std::array<double, 2>, 2> across;
    bool ridge = false;
    for (int e = 0; e < 2; ++e) {
      const int vi = i + e * ai, vj = j + e * aj;
      const double z = e == 0 ? z0 : z1;
      across[e][0] = (z - terrain.VertexHeight(vi - ci, vj - cj)) / cs;
      across[e][1] = (terrain.VertexHeight(vi + ci, vj + cj) - z) / cs;
      ridge = ridge || across[e][1] < across[e][0] - kRidgeSlope;
    }
    if (!ridge) return;
    std::array<Vec3, 4> normals;
    for (int e = 0; e < 2; ++e) {
      for (int side = 0; side < 2; ++side) {
        const double a = across[e][side];
        const Vec3 g = along_x ? Vec3(-along, -a, 1.0) : Vec3(-a, -along, 1.0);
        normals[2 * e + side] = g.normalized();
      }
    }
    const Vec3 axis = (normals[0] + normals[1] + normals[2] + normals[3]).normalized();
    double half_open = 0.0;
    for (const Vec3& g : normals)
      half_open = std::max(half_open, std::acos(std::min(1.0, axis.dot(g))));
    const Eigen::Vector2d v = terrain.VertexPosition(i, j);
    feature(Vec3(v.x(), v.y(), z0), Vec3(v.x() + ai * cs, v.y() + aj * cs, z1), axis,
            std::cos(std::min(half_open + kConeSlackAngle, 0.5 * std::numbers::pi)));
  };
  for (int j = j0; j <= j1; ++j) {
    for (int i = i0; i <= i1; ++i) {
      const Eigen::Vector2d v = terrain.VertexPosition(i, j);
      const double x0 = v.x(), x1 = v.x() + cs, y0 = v.y(), y1 = v.y() + cs;
      if (!smooth(i, j)) {
        const double top = terrain.VertexHeight(i, j);
        if (top < z_reach) continue;
        // Neighbour heights across the +x, -x, +y, -y edges (the grid's border continues the
        // column: no edge there).
        const double nx_hi = i < last_i ? NeighbourEdgeHeight(terrain, i + 1, j, 1, 0) : top;
        const double nx_lo = i > 0 ? NeighbourEdgeHeight(terrain, i - 1, j, -1, 0) : top;
        const double ny_hi = j < last_j ? NeighbourEdgeHeight(terrain, i, j + 1, 0, 1) : top;
        const double ny_lo = j > 0 ? NeighbourEdgeHeight(terrain, i, j - 1, 0, -1) : top;
        if (nx_hi < top) {
          feature(Vec3(x1, y0, top), Vec3(x1, y1, top), inv_sqrt2 * (up + Vec3::UnitX()), cos_edge);
        }
        if (nx_lo < top) {
          feature(Vec3(x0, y0, top), Vec3(x0, y1, top), inv_sqrt2 * (up - Vec3::UnitX()), cos_edge);
        }
        if (ny_hi < top) {
          feature(Vec3(x0, y1, top), Vec3(x1, y1, top), inv_sqrt2 * (up + Vec3::UnitY()), cos_edge);
        }
        if (ny_lo < top) {
          feature(Vec3(x0, y0, top), Vec3(x1, y0, top), inv_sqrt2 * (up - Vec3::UnitY()), cos_edge);
        }
        // Vertical corner edges where two convex top edges meet, down to the higher neighbour.
        for (const int cx : {0, 1}) {
          for (const int cy : {0, 1}) {
            const double nx = cx ? nx_hi : nx_lo, ny = cy ? ny_hi : ny_lo;
            if (!(nx < top && ny < top)) continue;
            const double x = cx ? x1 : x0, y = cy ? y1 : y0;
            const Vec3 axis = inv_sqrt2 * Vec3(cx ? 1.0 : -1.0, cy ? 1.0 : -1.0, 0.0);
            feature(Vec3(x, y, std::max(nx, ny)), Vec3(x, y, top), axis, cos_edge);
          }
        }
        continue;
      }
      // A smooth cell: its low-x and low-y edges when the cell beyond is smooth too, and its
      // high ones at the window's end (so each shared edge is tested once).
      if (smooth(i, j - 1)) smooth_edge(i, j, true);
      if (smooth(i - 1, j)) smooth_edge(i, j, false);
      if (j == j1 && smooth(i, j + 1)) smooth_edge(i, j + 1, true);
      if (i == i1 && smooth(i + 1, j)) smooth_edge(i + 1, j, false);
    }
  }

  // 3. Reduction.
  EmitContacts(box, shape_index, cands, contacts);
}

// ---- Capsules: the analytic path. ----

// A capsule's segment p(t) = a + t (b - a), t in [0, 1], against the terrain: g(t) = d(p(t)) - r
// with d the signed distance of NearestTerrainPoint and, from its outward normal n, the exact
// derivative g'(t) = n . (b - a) (the gradient of a signed distance is the unit normal of the
// nearest point).
// No default member initialisers: the buffers of them in MinimumScan and CollideCapsule are only
// read where written (see CellSurface in engine/foot_collision.cc for what filling them cost).
struct CapsuleSample {
  double t;
  double g;   // gap (m), < 0 overlapping
  double dg;  // dg/dt (m)
  Vec3 n_W;
  Vec3 q_W;  // the nearest terrain point (m)
};

struct CapsuleSegment {
  const terrains::Heightfield* terrain;
  Vec3 a;               // t = 0 end, in W (m)
  Vec3 ab;              // b - a (m)
  double radius;        // m
  double max_distance;  // NearestTerrainPoint's search radius (m)

  CapsuleSample At(double t) const {
    const TerrainProximity prox = NearestTerrainPoint(*terrain, a + t * ab, max_distance);
    return {t, prox.distance - radius, prox.n_W.dot(ab), prox.n_W, prox.p_W};
  }
};

// Sampling of a capsule's segment: intervals of this many cells, at most kMaxCapsuleIntervals
// of them. Half a cell against the former min(quarter cell, radius) (the shank: 1.75 cm, 14
// intervals): on the rough throughput bench 22 % fewer NearestTerrainPoint queries and half the
// MaxHeight culls per step, the same results in BodyCollisionTest's brute-force depth checks.
constexpr double kCapsuleSampleCells = 0.5;
constexpr int kMaxCapsuleIntervals = 1024;
// A derivative |g'(t)| below this (m per unit t) counts as level: a capsule lying parallel to a
// plane has no interior minimum (its two ends carry its contacts).
constexpr double kLevelSlope = 1e-9;
// Refinement of a bracketed minimum: at most this many evaluations, stopping once the
// first-order bound |g'| (bracket width) on the gap error falls below kRefineTolerance (m):
// 0.1 um, far below anything the contact solve resolves (1e-9 took 6.3 queries per refinement on
// the rough bench, this 5.7; rough fixed-work wall time 0.966).
constexpr int kMaxRefineIterations = 12;
constexpr double kRefineTolerance = 1e-7;
// An interior minimum with |n . axis| up to this is a smooth one: its sphere point p(t) - r n
// lies on the capsule's surface (to r (1 - cos) < 1e-10 m).
constexpr double kExposedAxial = 1e-4;
// Contact points closer than this along the segment merge, the deeper kept (m).
constexpr double kCapsuleMergeLength = 0.02;
constexpr double kCapsuleMergeCos = 0.9;  // ... and whose normals are within about 25 degrees
// Local minima of one capsule kept (the shallowest dropped beyond), and contact candidates.
constexpr int kMaxCapsuleMinima = 16;
// Ends of line contacts along planar faces kept (FaceBoundary), the first ones found.
constexpr int kMaxFaceBoundaries = 4;
// Each candidate's sphere may add the other terrain features within reach (CollideCapsule).
// A fast capsule's scan samples within the margin (CollideCapsule) are candidates too, the first
// kMaxFastSamples of them along the segment (a shank has at most 5 inner samples on 10 cm cells).
constexpr int kMaxFastSamples = 16;
constexpr int kMaxCapsulePoints =
    (kMaxCapsuleMinima + 2 + kMaxFaceBoundaries) * kMaxFeatureContacts + kMaxFastSamples;
// A line contact: a capsule within this |n . axis| of parallel to a planar face (about 17
// degrees), and the boundary of its patch located to this length along the segment (m).
constexpr double kLineContactAxial = 0.3;
constexpr double kFaceBoundaryLength = 5e-4;
constexpr int kMaxFaceBoundaryIterations = 10;
constexpr double kFaceBoundaryInset = 1e-5;  // the analytic boundary's query, inside the face (m)
// Normals that agree to this (components, and 1 - cosine) count as one face's.
constexpr double kSameFaceTolerance = 1e-12;
// The segment is culled (CollideCapsule's scan) in chunks of this many sample intervals. One
// interval per chunk: the tightest cull, which skips most samples of a shank whose lower end is
// near the ground (measured on rough terrain under random PD targets: 14% fewer ns per step than
// chunks of 4; no change on flat ground).
constexpr int kChunkIntervals = 1;
// A sample interval that may hide a minimum is bisected at most this many times.
constexpr int kMaxSplits = 3;

// How many of n's components vanish (to kSameFaceTolerance): 2 for a planar face of a blocky
// cell (or a level smooth one), 1 for a blocky edge (its direction), 0 at a corner vertex and,
// but for a measure-zero set of points, on a curved smooth patch.
int AxisComponents(const Vec3& n) {
  const Vec3 a = n.cwiseAbs();
  return (a.x() < kSameFaceTolerance) + (a.y() < kSameFaceTolerance) + (a.z() < kSameFaceTolerance);
}

// The minimum in (lo.t, hi.t) of the cubic Hermite interpolant of g (values and slopes at both
// ends), where g'(lo) < 0 < g'(hi): the root of its derivative, a quadratic that is negative at
// lo and positive at hi, where it rises. NaN if rounding leaves no such root inside.
double HermiteMinimum(const CapsuleSample& lo, const CapsuleSample& hi) {
  const double w = hi.t - lo.t;
  // p(s) on s = (t - lo.t) / w in [0, 1]: p'(s) = a s^2 + b s + c.
  const double m0 = lo.dg * w, m1 = hi.dg * w, dp = lo.g - hi.g;
  const double a = 6.0 * dp + 3.0 * (m0 + m1), b = -6.0 * dp - 4.0 * m0 - 2.0 * m1, c = m0;
  const auto rising_inside = [&](double s) { return s > 0.0 && s < 1.0 && 2.0 * a * s + b > 0.0; };
  double s = std::numeric_limits<double>::quiet_NaN();
  if (a == 0.0) {
    if (b != 0.0 && rising_inside(-c / b)) s = -c / b;
  } else {
    const double disc = b * b - 4.0 * a * c;
    if (disc >= 0.0) {
      // The two roots without cancellation: q / a and c / q.
      const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
      if (rising_inside(q / a)) {
        s = q / a;
      } else if (q != 0.0 && rising_inside(c / q)) {
        s = c / q;
      }
    }
  }
  return lo.t + s * w;
}

// A minimum of g in [lo.t, hi.t], where g'(lo) < 0 < g'(hi): Illinois-type regula falsi on g'
// (superlinear at a smooth minimum; a kink of g, where g' jumps, is a root of g' as well), its
// first point `hint` when that lies inside the bracket (where the capsule touched in the last
// step, CollideCapsule), else the minimum of the cubic Hermite interpolant of the bracketing
// samples (HermiteMinimum: g's values as well as its slopes; on the rough throughput bench 4.2
// evaluations per refinement instead of 5.3, the rough probe 1.5 % faster; from the cubic at every
// step, without Illinois' halving, it took 5.6), the best sample seen returned, and the final
// bracket in *lo_end, *hi_end (the bracket may hold more than one minimum; the refinement converges
// to one of them). It stops once a sample's |g'| times the bracket's width is below
// kRefineTolerance (bounding the part of the bracket on the minimum's side of the sample instead
// took 5 % fewer queries, but left |n . axis| at up to 1.6e-4 at smooth minima, beyond
// kExposedAxial), or early once g cannot fall below `margin` inside the bracket (g is
// `length`-Lipschitz in t): no sample it could still take would be a contact or replace a best
// sample that is one. Half the refinements on the rough bench end above the margin (a shank's
// lowest part passing over a bump), most of them clear of it after one or two iterations.
CapsuleSample RefineMinimum(const CapsuleSegment& seg, CapsuleSample lo, CapsuleSample hi,
                            double length, double margin, double hint, CapsuleSample* lo_end,
                            CapsuleSample* hi_end) {
  CapsuleSample best = lo.g <= hi.g ? lo : hi;
  double dlo = lo.dg, dhi = hi.dg;  // derivatives as used by the secant (Illinois-halved)
  int side = 0;                     // which end the last iteration moved: -1 lo, +1 hi
  for (int it = 0; it < kMaxRefineIterations; ++it) {
    const double w = hi.t - lo.t;
    double t = lo.t - dlo * w / (dhi - dlo);
    if (it == 0) {
      const double first = hint > lo.t && hint < hi.t ? hint : HermiteMinimum(lo, hi);
      if (!std::isnan(first)) t = first;
    }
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
    if (0.5 * (lo.g + hi.g - (hi.t - lo.t) * length) >= margin) break;
  }
  *lo_end = lo;
  *hi_end = hi;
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
  // The nearest feature changes inside, at a blocky feature (an edge's minimum beside another
  // edge's, a crease between them): g is not smooth there and the interpolant below proves
  // nothing. (On smooth cells the normal turns continuously, but for creases over concave parts.)
  if (lo.n_W.dot(hi.n_W) < kCapsuleMergeCos &&
      (AxisComponents(lo.n_W) > 0 || AxisComponents(hi.n_W) > 0)) {
    return true;
  }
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
  MinimumScan(const CapsuleSegment& segment, double segment_length, double detection_margin,
              std::span<const Contact> previous_contacts, int shape)
      : seg(segment),
        length(segment_length),
        margin(detection_margin),
        previous(previous_contacts),
        shape_index(shape) {}

  const CapsuleSegment& seg;
  double length;  // of the segment (m)
  double margin;  // m
  bool descending = false;
  CapsuleSample last_descending;                        // valid while descending
  std::array<CapsuleSample, kMaxCapsuleMinima> minima;  // refined, the deepest kept
  int num_minima = 0;
  // Hints: where the capsule's contacts of the last step (`previous` on shape_index) lie along
  // it now, p + r n back on its axis as t; a bracket holding one is refined from there. Found at
  // the first refinement (a scan that refines nothing, most of them, does not look). A capsule
  // resting on the ground has moved little since, so its minima lie close by: on the rough
  // throughput bench two thirds of the refinements start from one, and the refinements take 3.3
  // distance queries each instead of 4.2, the same contacts to the refinement's tolerance.
  std::span<const Contact> previous;
  int shape_index;
  bool have_hints = false;
  std::array<double, kMaxContactsPerShape> hints;
  int num_hints = 0;

  void FindHints() {
    have_hints = true;
    const double inv_length2 = 1.0 / seg.ab.squaredNorm();
    for (const Contact& c : previous) {
      if (c.shape != shape_index || num_hints == kMaxContactsPerShape) continue;
      hints[num_hints++] = (c.p_W + seg.radius * c.n_W - seg.a).dot(seg.ab) * inv_length2;
    }
  }

  void Feed(const CapsuleSample& s) {
    if (s.dg < -kLevelSlope) {
      last_descending = s;
      descending = true;
    } else if (s.dg > kLevelSlope && descending) {
      descending = false;
      Refine(last_descending, s, kMaxSplits);
    }
  }

  // The minimum bracketed by [lo, hi] (g'(lo) < 0 < g'(hi)), and any the refinement's final
  // bracket left out on either side (Hidden). Traced in the stress test on stepping stones: a
  // shank passing over a stone's top edge beside the pit's other wall, one sample interval held a
  // shallow minimum on that wall's edge just before the crease where the nearer feature changes,
  // and past it the deep one on the top edge (gap 0.9 against 0.2 cm); the refinement took the
  // first, the shank got no contact on the edge and sank 1.6 cm into it within two steps.
  void Refine(const CapsuleSample& lo, const CapsuleSample& hi, int splits) {
    if (!have_hints) FindHints();
    double hint = std::numeric_limits<double>::quiet_NaN();
    for (int k = 0; k < num_hints && std::isnan(hint); ++k) {
      if (hints[k] > lo.t && hints[k] < hi.t) hint = hints[k];
    }
    CapsuleSample lo_end, hi_end;
    Keep(RefineMinimum(seg, lo, hi, length, margin, hint, &lo_end, &hi_end));
    Hidden(lo, lo_end, splits);
    Hidden(hi_end, hi, splits);
  }

  // Minima inside [lo, hi], whose ends' slopes do not bracket one, that MayHideMinimum suspects:
  // bisected up to `splits` times, each half with a bracket refined.
  void Hidden(const CapsuleSample& lo, const CapsuleSample& hi, int splits) {
    if (splits == 0 || !MayHideMinimum(lo, hi, length, margin)) return;
    const CapsuleSample mid = seg.At(0.5 * (lo.t + hi.t));
    for (const auto& [l, h] : {std::pair{lo, mid}, std::pair{mid, hi}}) {
      if (l.dg < -kLevelSlope && h.dg > kLevelSlope) {
        Refine(l, h, splits - 1);
      } else {
        Hidden(l, h, splits - 1);
      }
    }
  }

  // Keeps a refined minimum within the margin, the deepest kMaxCapsuleMinima.
  void Keep(const CapsuleSample& m) {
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

// Whether n is a planar face's normal: along a coordinate axis (to rounding), as
// NearestTerrainPoint reports it for a point nearest to the top or a wall of a blocky cell or to
// a level smooth cell (an edge's or a curved patch's normal is not, but for a measure-zero set of
// points).
bool IsFaceNormal(const Vec3& n) { return AxisComponents(n) == 2; }

// Whether two samples' nearest points lie on one planar face (the normals agree to rounding; past
// a face's edge by delta at distance d the normal turns by delta / d).
bool OnOneFace(const Vec3& n0, const Vec3& n1) { return n0.dot(n1) >= 1.0 - kSameFaceTolerance; }

// The far end of a line contact: `on`'s nearest point lies on a planar face and `off`'s does not
// (another feature: the face's edge past its corner, or another face). Returns a sample on the
// face within kFaceBoundaryLength of where the segment leaves the face's region. A capsule lying
// along a face has a near-constant gap over the face and no interior minimum there (the gap keeps
// falling towards its other end, or is level), so without this its one contact would be at that
// end and it could rotate about it into the face at the corner.
// Where off's nearest point is on a straight edge of the face, the region ends at the plane
// through that edge perpendicular to the face, whose normal is the in-face part of off's offset
// from its nearest point: one query just inside it settles the common case; otherwise (a corner
// vertex, a concave crease, rounding) bisection between the two samples.
CapsuleSample FaceBoundary(const CapsuleSegment& seg, double length, CapsuleSample on,
                           CapsuleSample off) {
  const Vec3 offset = seg.a + off.t * seg.ab - off.q_W;
  const Vec3 across = offset - offset.dot(on.n_W) * on.n_W;  // in the face, away from it
  const double rate = seg.ab.dot(across);
  if (std::abs(rate) > 0.0) {
    double t = (off.q_W - seg.a).dot(across) / rate;
    t += (on.t < off.t ? -1.0 : 1.0) * kFaceBoundaryInset / length;  // onto the face's side
    if ((t - on.t) * (off.t - t) > 0.0) {
      const CapsuleSample s = seg.At(t);
      if (OnOneFace(s.n_W, on.n_W)) return s;
      off = s;
    }
  }
  for (int it = 0;
       it < kMaxFaceBoundaryIterations && std::abs(off.t - on.t) * length > kFaceBoundaryLength;
       ++it) {
    const CapsuleSample mid = seg.At(0.5 * (on.t + off.t));
    if (OnOneFace(mid.n_W, on.n_W)) {
      on = mid;
    } else {
      off = mid;
    }
  }
  return on;
}

// A contact candidate of a capsule.
// No default member initialisers: CollideCapsule's buffer of kMaxCapsulePoints (5 KB) is only
// read where written, and initialising it took 1 % of the rough bench's step.
struct CapsulePoint {
  double t;      // along the segment
  double depth;  // m, > 0 overlapping
  Vec3 p_W;
  Vec3 n_W;
};

// Appends the capsule's contacts: every local minimum of g along the segment with g < margin,
// and the ends (so a capsule lying on flat ground rests on both), each with the other terrain
// features its sphere reaches, at most kMaxContactsPerShape, the deepest first, points within
// kCapsuleMergeLength along the segment with similar normals (kCapsuleMergeCos) merged.
// margin: the shape's detection margin (ShapeMargin), contact_margin its part without the
// speculative travel; z_top: the terrain's maximum over the capsule's footprint (its world AABB,
// xy grown by the margin), as CollideBodies culled it with; previous: the last step's contacts
// (ContactSolverWorkspace::previous), whose points on this shape are the refinement's hints.
void CollideCapsule(const CollisionShape& shape, int shape_index, const Transform& X_WS,
                    double margin, double contact_margin, double z_top,
                    const terrains::Heightfield& terrain, std::span<const Contact> previous,
                    ContactSet* contacts) {
  const double r = shape.radius;
  // A capsule whose speculative travel exceeds its radius (ShapeMargin) turns or shifts in the
  // step by more than the linearised contacts at its minima hold: every scan sample within the
  // margin is a contact candidate too. Traced in the stress test on stepping stones (a shank at
  // 7.8 m/s, margin 6.3 cm, pivoting over a stone's top edge into its wall): with contacts at
  // the minima alone it sank 2.7 cm into the wall within four steps, with these 0.35 cm
  // (ContactTest.FastShankOverAStoneEdgeIsHeldBySampleContacts).
  const bool fast = margin - contact_margin > r;
  const double length = 2.0 * shape.half_length;
  const Vec3 axis = X_WS.R.col(2);
  CapsuleSegment seg{&terrain, X_WS.p - shape.half_length * axis, length * axis, r, 0.0};
  // Sample spacing half a cell (kCapsuleSampleCells): every cell the segment crosses has a
  // sample or two, and an interval whose ends do not bracket a minimum but may hide one is
  // bisected (MayHideMinimum). An even number of intervals, so the middle is a sample too.
  const double spacing = kCapsuleSampleCells * terrain.cell_size();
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
  const auto add_candidate = [&](const CapsuleSample& m) {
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
  // Each sample's nearest feature, and the other features its sphere reaches (two top edges
  // meeting at a step's inner corner, both within the radius): a contact each, as the feet get,
  // so that the capsule cannot slide off the nearest edge into the other.
  const auto add_sample = [&](const CapsuleSample& m) {
    add_candidate(m);
    // No other feature is within r + margin of a sphere whose nearest one is not (an end clear of
    // the terrain by the margin: 39 % of these searches on the rough bench).
    if (!(m.g < margin)) return;
    if (!(m.g > -r)) return;  // the axis inside the terrain: its one shortest way out
    std::array<TerrainProximity, kMaxFeatureContacts> features;
    const int count = NearestTerrainFeatures(terrain, seg.a + m.t * seg.ab, r + margin, &features);
    for (int f = 0; f < count; ++f) {
      if (features[f].n_W.dot(m.n_W) >= kCapsuleMergeCos) continue;  // the sample's own
      add_candidate({m.t, features[f].distance - r, features[f].n_W.dot(seg.ab), features[f].n_W,
                     features[f].p_W});
    }
  };

  // Scan, chunk by chunk of kChunkIntervals sample intervals: a chunk whose swept spheres' AABB
  // is clear of z_top, the terrain's maximum under the whole shape, by the margin holds no
  // contact and is not sampled (most of an upright shank), nor does one that
  // SegmentClearOfTerrain certifies clear by per-cell planes over the surface (most chunks of a
  // shank whose lower end hovers over rough ground, within the reach of the bumps around it:
  // about 10 % more rough steps per second, and no trajectory of the rough or stairs probes
  // changed, though in principle the skipped samples could have shifted a neighbouring
  // minimum's bracket). A test of the chunk's AABB against terrain.MaxHeight over its own
  // footprint between the two culled a third of the chunks it saw, but SegmentClearOfTerrain
  // culls those too (the rough and stairs probes' trajectories were the same bits without it,
  // and the rough probe 1.2 % faster). Then the minima and the ends (if sampled) become contact
  // candidates.
  if (!X_WS.p.allFinite() || !axis.allFinite()) return;
  MinimumScan scan(seg, length, margin, previous, shape_index);
  // Line contacts' far ends between consecutive samples s0, s1 (FaceBoundary): where one lies on
  // a planar face within the margin, nearly parallel to it, and the other's nearest feature is
  // different.
  std::array<CapsuleSample, kMaxFaceBoundaries> boundaries;
  int num_boundaries = 0;
  const auto face_boundary = [&](const CapsuleSample& on, const CapsuleSample& off) {
    if (num_boundaries == kMaxFaceBoundaries || !(on.g < margin) || !IsFaceNormal(on.n_W) ||
        OnOneFace(off.n_W, on.n_W) || !(std::abs(on.n_W.dot(axis)) < kLineContactAxial)) {
      return;
    }
    boundaries[num_boundaries++] = FaceBoundary(seg, length, on, off);
  };
  if (terrain.min_height() == terrain.max_height()) {
    // Level terrain: g(t) is linear, so the scan would find no interior minimum; the ends carry
    // the contacts.
    add_sample(seg.At(0.0));
    add_sample(seg.At(1.0));
  } else {
    CapsuleSample last;  // the scan's last sample
    bool have_last = false;
    const auto t_at = [&](int k) {
      return k == intervals ? 1.0 : static_cast<double>(k) / intervals;
    };
    int fast_samples = 0;
    for (int c0 = 0; c0 < intervals; c0 += kChunkIntervals) {
      const int c1 = std::min(intervals, c0 + kChunkIntervals);
      const Vec3 p0 = seg.a + t_at(c0) * seg.ab, p1 = seg.a + t_at(c1) * seg.ab;
      // The chunk's footprint lies in the shape's, whose terrain maximum is z_top: a chunk clear
      // of that (a shank's upper chunks) needs no query of its own.
      const double bottom = std::min(p0.z(), p1.z()) - r;
      if (bottom > z_top + margin || SegmentClearOfTerrain(terrain, p0, p1, r + margin)) {
        have_last = false;
        scan.descending = false;
        continue;
      }
      for (int k = have_last ? c0 + 1 : c0; k <= c1; ++k) {
        const CapsuleSample s = seg.At(t_at(k));
        if (fast && s.g < margin && k != 0 && k != intervals && fast_samples < kMaxFastSamples) {
          add_candidate(s);  // the ends: below, with their other features
          ++fast_samples;
        }
        if (have_last) {
          scan.Interval(last, s, kMaxSplits);
          face_boundary(last, s);
          face_boundary(s, last);
        } else {
          scan.Feed(s);
        }
        if (k == 0 || k == intervals) add_sample(s);  // an end
        last = s;
        have_last = true;
      }
    }
  }
  for (int k = 0; k < scan.num_minima; ++k) add_sample(scan.minima[k]);
  for (int k = 0; k < num_boundaries; ++k) add_sample(boundaries[k]);

  // Deepest first, merged along the segment.
  std::array<int, kMaxContactsPerShape> chosen;
  int num_chosen = 0;
  while (num_chosen < kMaxContactsPerShape) {
    int best = -1;
    for (int k = 0; k < num_points; ++k) {
      bool near_chosen = false;
      for (int c = 0; c < num_chosen && !near_chosen; ++c) {
        const CapsulePoint& other = points[chosen[c]];
        near_chosen = std::abs(points[k].t - other.t) * length < kCapsuleMergeLength &&
                      points[k].n_W.dot(other.n_W) >= kCapsuleMergeCos;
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

double ShapeSpeed(const CollisionShape& shape, const Motion& v_b) {
  return (v_b.lin + v_b.ang.cross(shape.X_BS.p)).norm() + v_b.ang.norm() * ShapeExtent(shape);
}

double ShapeMargin(const Model& model, double speed) {
  return model.options.contact_margin +
         std::min(kMaxSpeculativeTravel, 1.5 * model.options.dt * speed);
}

void CollideBodies(const Model& model, const terrains::Heightfield& terrain, const Data& data,
                   ContactSet* contacts) {
  for (int s = 0; s < static_cast<int>(model.collision_shapes.size()); ++s) {
    const CollisionShape& shape = model.collision_shapes[s];
    const Transform X_WS = data.X_WB[shape.body] * shape.X_BS;
    Vec3 lo, hi;
    WorldAabb(shape, X_WS, &lo, &hi);
    // Cull by the terrain's highest point (one comparison: most shapes, most steps), first with
    // the largest margin any speed gives (the thighs and the base over flat ground: no speed
    // needed), then by the exact terrain maximum under the footprint.
    if (lo.z() > terrain.max_height() + model.options.contact_margin + kMaxSpeculativeTravel) {
      continue;
    }
    const double margin = ShapeMargin(model, ShapeSpeed(shape, data.v_body[shape.body]));
    if (lo.z() > terrain.max_height() + margin) continue;
    lo.head<2>().array() -= margin;
    hi.head<2>().array() += margin;
    const double z_top = terrain.MaxHeight(lo.x(), lo.y(), hi.x(), hi.y());
    if (lo.z() > z_top + margin) continue;
    if (shape.type == CollisionShape::Type::kCapsule) {
      CollideCapsule(
          shape, s, X_WS, margin, model.options.contact_margin, z_top, terrain,
          std::span<const Contact>(data.solver.previous.data(), data.solver.num_previous),
          contacts);
    } else {
      CollideBox(shape, s, X_WS, margin, lo, hi, z_top, terrain, contacts);
    }
  }
}

}  // namespace springbok::engine
