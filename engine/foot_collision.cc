#include "engine/foot_collision.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>

namespace springbok::engine {
namespace {

using terrains::Heightfield;
using terrains::Interpolation;

// Inside the terrain, look this many cells around the point for a shorter way out than straight
// up (bounds the work for a point deep inside a solid).
constexpr double kDeepSearchCells = 4.0;
// Projected Newton on a convex bilinear patch: iteration cap, step halvings, the step length [m]
// at which it has converged (quadratic convergence: the distance is then exact to rounding), and
// the step length [m] below which a step is taken without the decrease test.
constexpr int kMaxNewtonIterations = 20;
constexpr int kMaxHalvings = 12;
constexpr double kNewtonTolerance = 1e-13;
constexpr double kLocalStep = 1e-7;
// A patch is treated as convex for a query point when |z_XY| * max|z - q_z| stays below this
// (f is then strictly convex over the searched box, see NewtonNearest).
constexpr double kConvexityLimit = 0.9;
// Non-convex patches: samples along X, then golden-section iterations in the best bracket until
// it is narrower than kGoldenTolerance [m] (the distance, stationary there, is then exact to
// ~1e-18 m; at most kGoldenIterations, 0.618^60 of a bracket).
constexpr int kRuledSamples = 16;
constexpr int kGoldenIterations = 60;
constexpr double kGoldenTolerance = 1e-9;
// Cells per window row whose surfaces are kept for the next row's walls.
constexpr int kRowCache = 8;
// Below this distance [m] the direction to the nearest point is noise: use the surface normal.
constexpr double kTinyDistance = 1e-10;

// Corner heights [m] of the surface of cell (i, j), for any (i, j): cells outside the grid are
// the border continued by clamping exactly as Height() continues it (smooth: vertex indices
// clamped; blocky: the top of the clamped cell). All four are equal for a blocky cell.
struct CellSurface {
  bool flat = true;  // constant height (a blocky top or a level smooth cell)
  double z00 = 0.0, z10 = 0.0, z01 = 0.0, z11 = 0.0;
};

inline CellSurface SurfaceOf(const Heightfield& terrain, int i, int j) {
  const int nx = terrain.nx();
  CellSurface s;
  if (i >= 0 && j >= 0 && i < nx - 1 && j < terrain.ny() - 1) {  // in the grid: direct reads
    const std::size_t k = static_cast<std::size_t>(j) * nx + i;
    const double* z = terrain.heights().data() + k;
    s.z00 = z[0];
    if (terrain.cell_modes()[k - j] == Interpolation::kBlocky) {
      s.z10 = s.z01 = s.z11 = s.z00;
      return s;
    }
    s.z10 = z[1];
    s.z01 = z[nx];
    s.z11 = z[nx + 1];
  } else if (terrain.CellMode(i, j) == Interpolation::kBlocky) {
    s.z00 = s.z10 = s.z01 = s.z11 =
        terrain.VertexHeight(std::clamp(i, 0, nx - 2), std::clamp(j, 0, terrain.ny() - 2));
    return s;
  } else {
    s.z00 = terrain.VertexHeight(i, j);
    s.z10 = terrain.VertexHeight(i + 1, j);
    s.z01 = terrain.VertexHeight(i, j + 1);
    s.z11 = terrain.VertexHeight(i + 1, j + 1);
  }
  s.flat = s.z00 == s.z10 && s.z00 == s.z01 && s.z00 == s.z11;
  return s;
}

// The best surface point so far, as the offset from it to the query point.
struct Nearest {
  double dist2 = 0.0;         // |delta|^2 (m^2)
  Vec3 delta = Vec3::Zero();  // query point minus surface point (m)
};

void Offer(double dx, double dy, double dz, Nearest* best) {
  const double d2 = dx * dx + dy * dy + dz * dz;
  if (d2 < best->dist2) {
    best->dist2 = d2;
    best->delta = Vec3(dx, dy, dz);
  }
}

// Distance [m] from v to the interval [lo, hi] (0 inside it).
double OutsideBy(double v, double lo, double hi) {
  return v < lo ? lo - v : (v > hi ? v - hi : 0.0);
}

// A smooth cell's patch in cell-local metres X, Y in [0, h]: z = a + b X + c Y + d X Y. It is
// Height()'s bilinear interpolation written as a polynomial (equal to rounding).
struct Bilinear {
  double a, b, c, d;
  double Z(double X, double Y) const { return a + b * X + c * Y + d * X * Y; }
};

double Dist2(const Bilinear& s, const Vec3& q, double X, double Y) {
  const double ex = X - q.x(), ey = Y - q.y(), ez = s.Z(X, Y) - q.z();
  return ex * ex + ey * ey + ez * ez;
}

// An axis-aligned rectangle [x0, x1] x [y0, y1] of a cell, in its local metres.
struct Box {
  double x0, x1, y0, y1;
};

// f(X, Y) = |(X, Y, z(X, Y)) - q|^2 minimised over the closed box by projected Newton (Bertsekas
// 1982): variables at a bound that the gradient pushes against are held, the others take the
// Newton step, projected onto the box, halved until f does not increase.
//   grad f / 2 = (X - q_x + e z_X, Y - q_y + e z_Y),  e = z - q_z,
//   Hess f / 2 = I + g g^T + e d [[0, 1], [1, 0]],     g = (z_X, z_Y) = (b + d Y, c + d X).
// Strictly convex over the box when |d| max|e| < 1, the caller's condition: the result is then
// the unique minimiser.
void NewtonNearest(const Bilinear& s, const Box& box, const Vec3& q, double* X_out, double* Y_out) {
  double X = std::clamp(q.x(), box.x0, box.x1);
  double Y = std::clamp(q.y(), box.y0, box.y1);
  double f = Dist2(s, q, X, Y);
  for (int it = 0; it < kMaxNewtonIterations; ++it) {
    const double zx = s.b + s.d * Y;
    const double zy = s.c + s.d * X;
    const double e = s.Z(X, Y) - q.z();
    const double gx = X - q.x() + e * zx;
    const double gy = Y - q.y() + e * zy;
    const bool hold_x = (X <= box.x0 && gx > 0.0) || (X >= box.x1 && gx < 0.0);
    const bool hold_y = (Y <= box.y0 && gy > 0.0) || (Y >= box.y1 && gy < 0.0);
    if (hold_x && hold_y) break;  // a corner satisfying the optimality conditions
    const double hxx = 1.0 + zx * zx;
    const double hyy = 1.0 + zy * zy;
    const double hxy = zx * zy + e * s.d;
    double dx = 0.0, dy = 0.0;
    if (hold_x) {
      dy = -gy / hyy;
    } else if (hold_y) {
      dx = -gx / hxx;
    } else {
      const double det = hxx * hyy - hxy * hxy;
      dx = (hxy * gy - hyy * gx) / det;
      dy = (hxy * gx - hxx * gy) / det;
    }
    double alpha = 1.0;
    bool accepted = false;
    double Xn = X, Yn = Y, fn = f;
    for (int k = 0; k < kMaxHalvings; ++k, alpha *= 0.5) {
      Xn = std::clamp(X + alpha * dx, box.x0, box.x1);
      Yn = std::clamp(Y + alpha * dy, box.y0, box.y1);
      fn = Dist2(s, q, Xn, Yn);
      // Near the minimum f changes below its rounding: take the (quadratically converging)
      // Newton step without the decrease test.
      if (fn <= f || std::abs(Xn - X) + std::abs(Yn - Y) < kLocalStep) {
        accepted = true;
        break;
      }
    }
    if (!accepted) break;
    const double step = std::abs(Xn - X) + std::abs(Yn - Y);
    X = Xn;
    Y = Yn;
    f = fn;
    if (step < kNewtonTolerance) break;
  }
  *X_out = X;
  *Y_out = Y;
}

// min over Y in [y0, y1] of f(X, Y) at fixed X: the patch's ruling at X is a straight segment
// (X, Y, z0 + m Y), so its closest point is the clamped projection.
double RuledDist2(const Bilinear& s, const Box& box, const Vec3& q, double X, double* Y) {
  const double z0 = s.a + s.b * X;
  const double m = s.c + s.d * X;
  *Y = std::clamp((q.y() + m * (q.z() - z0)) / (1.0 + m * m), box.y0, box.y1);
  return Dist2(s, q, X, *Y);
}

// Non-convex case (the point is beyond a focal distance of a strongly twisted patch): minimise
// the exact 1-D function X -> min_Y f(X, Y) over [x0, x1] by sampling and a golden-section
// refinement of the best sample's bracket.
void RuledNearest(const Bilinear& s, const Box& box, const Vec3& q, double* X_out, double* Y_out) {
  const double step = (box.x1 - box.x0) / kRuledSamples;
  const auto sample = [&](int k) { return k == kRuledSamples ? box.x1 : box.x0 + k * step; };
  double Y = 0.0;
  int best_k = 0;
  double best_f = std::numeric_limits<double>::infinity();
  for (int k = 0; k <= kRuledSamples; ++k) {
    const double f = RuledDist2(s, box, q, sample(k), &Y);
    if (f < best_f) {
      best_f = f;
      best_k = k;
    }
  }
  double best_x = sample(best_k);
  constexpr double kInvPhi = 0.6180339887498949;  // (sqrt(5) - 1) / 2
  double lo = sample(std::max(best_k - 1, 0));
  double hi = sample(std::min(best_k + 1, kRuledSamples));
  double x1 = hi - kInvPhi * (hi - lo), x2 = lo + kInvPhi * (hi - lo);
  double f1 = RuledDist2(s, box, q, x1, &Y), f2 = RuledDist2(s, box, q, x2, &Y);
  for (int it = 0; it < kGoldenIterations && hi - lo > kGoldenTolerance; ++it) {
    if (f1 < f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - kInvPhi * (hi - lo);
      f1 = RuledDist2(s, box, q, x1, &Y);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + kInvPhi * (hi - lo);
      f2 = RuledDist2(s, box, q, x2, &Y);
    }
  }
  if (f1 < best_f) {
    best_x = x1;
    best_f = f1;
  }
  if (f2 < best_f) best_x = x2;
  RuledDist2(s, box, q, best_x, &Y);
  *X_out = best_x;
  *Y_out = Y;
}

// The top of one cell (q in the cell's local metres, q_z absolute), skipped when a lower bound
// on its distance (to the cell's footprint and height range) cannot beat the best so far.
void OfferTop(const CellSurface& s, double h, const Vec3& q, Nearest* best) {
  const double ex = q.x() - std::clamp(q.x(), 0.0, h);
  const double ey = q.y() - std::clamp(q.y(), 0.0, h);
  const double z_lo = std::min(std::min(s.z00, s.z10), std::min(s.z01, s.z11));
  const double z_hi = std::max(std::max(s.z00, s.z10), std::max(s.z01, s.z11));
  const double ez = OutsideBy(q.z(), z_lo, z_hi);
  if (ex * ex + ey * ey + ez * ez >= best->dist2) return;
  if (s.flat) {
    Offer(ex, ey, q.z() - s.z00, best);
    return;
  }
  const Bilinear patch{s.z00, (s.z10 - s.z00) / h, (s.z01 - s.z00) / h,
                       (s.z11 - s.z10 - s.z01 + s.z00) / (h * h)};
  // A point that beats the best so far lies less than its distance D from q, so within the part
  // of the cell less than D from q horizontally: search only there. That keeps e small, so the
  // convexity condition (on the box's corners, where a bilinear function has its extremes) holds
  // in all but strongly twisted cells.
  const double reach = std::sqrt(best->dist2);
  const Box box{std::max(q.x() - reach, 0.0), std::min(q.x() + reach, h),
                std::max(q.y() - reach, 0.0), std::min(q.y() + reach, h)};
  const double e_max = std::max(std::max(std::abs(patch.Z(box.x0, box.y0) - q.z()),
                                         std::abs(patch.Z(box.x1, box.y0) - q.z())),
                                std::max(std::abs(patch.Z(box.x0, box.y1) - q.z()),
                                         std::abs(patch.Z(box.x1, box.y1) - q.z())));
  double X = 0.0, Y = 0.0;
  if (std::abs(patch.d) * e_max < kConvexityLimit) {
    NewtonNearest(patch, box, q, &X, &Y);
  } else {
    RuledNearest(patch, box, q, &X, &Y);
  }
  Offer(q.x() - X, q.y() - Y, q.z() - patch.Z(X, Y), best);
}

// Closest point of the segment (t0, z0)-(t1, z1) to (qt, qz) in a wall's plane; returns the
// squared distance.
double SegmentDist2(double qt, double qz, double t0, double z0, double t1, double z1, double* t,
                    double* z) {
  const double dt = t1 - t0, dz = z1 - z0;
  const double len2 = dt * dt + dz * dz;
  const double u =
      len2 > 0.0 ? std::clamp(((qt - t0) * dt + (qz - z0) * dz) / len2, 0.0, 1.0) : 0.0;
  *t = t0 + u * dt;
  *z = z0 + u * dz;
  return (qt - *t) * (qt - *t) + (qz - *z) * (qz - *z);
}

// A wall on a cell edge: the vertical region between two edge height lines over t in [0, h],
// la(t) from la0 to la1 (one cell's edge) and lb(t) from lb0 to lb1 (the neighbour's). `perp` is
// the query's offset from the wall plane, (qt, qz) its coordinates in the plane. Writes the
// nearest wall point (t, z) and returns false when the bound rules the wall out.
bool WallNearest(double perp, double qt, double qz, double h, double la0, double la1, double lb0,
                 double lb1, double best_dist2, double* t, double* z) {
  if (la0 == lb0 && la1 == lb1) return false;  // no wall: the cells meet
  const double et = qt - std::clamp(qt, 0.0, h);
  const double z_lo = std::min(std::min(la0, la1), std::min(lb0, lb1));
  const double z_hi = std::max(std::max(la0, la1), std::max(lb0, lb1));
  const double ez = OutsideBy(qz, z_lo, z_hi);
  if (perp * perp + et * et + ez * ez >= best_dist2) return false;
  if (et == 0.0) {
    const double u = qt / h;
    const double za = la0 + u * (la1 - la0), zb = lb0 + u * (lb1 - lb0);
    if (qz >= std::min(za, zb) && qz <= std::max(za, zb)) {  // projects onto the wall
      *t = qt;
      *z = qz;
      return true;
    }
  }
  // Otherwise the nearest point is on the region's outline: the two lines and the end segments.
  double tt = 0.0, zz = 0.0;
  double d2 = SegmentDist2(qt, qz, 0.0, la0, h, la1, t, z);
  const auto consider = [&](double t0, double z0, double t1, double z1) {
    const double e2 = SegmentDist2(qt, qz, t0, z0, t1, z1, &tt, &zz);
    if (e2 < d2) {
      d2 = e2;
      *t = tt;
      *z = zz;
    }
  };
  consider(0.0, lb0, h, lb1);
  consider(0.0, std::min(la0, lb0), 0.0, std::max(la0, lb0));
  consider(h, std::min(la1, lb1), h, std::max(la1, lb1));
  return true;
}

}  // namespace

TerrainProximity NearestTerrainPoint(const Heightfield& terrain, const Vec3& p_W,
                                     double max_distance) {
  TerrainProximity out;
  if (!p_W.allFinite()) {
    out.distance = std::numeric_limits<double>::infinity();
    out.p_W = p_W;
    return out;
  }
  const double h = terrain.cell_size();
  // The surface point straight above or below p is a candidate: the nearest is no farther, so
  // it bounds the search. Inside the terrain iff below Height().
  const double vertical = p_W.z() - terrain.Height(p_W.x(), p_W.y());
  const bool inside = vertical < 0.0;
  const double cap = inside ? std::max(max_distance, kDeepSearchCells * h) : max_distance;
  const double radius = std::min(std::abs(vertical), cap);
  // Only points closer than the vertical one and within the cap can matter: cells that cannot
  // beat both are skipped (the vertical point is kept when none does).
  Nearest best{radius * radius, Vec3(0.0, 0.0, vertical)};

  // p relative to vertex (0, 0) [m]. Past the border the terrain does not vary across it, so a
  // point farther out than the search window is moved in to just beyond the border: distances
  // and offsets are unchanged and cell indices stay small.
  const double x_far = (terrain.nx() - 1) * h + radius + h;
  const double y_far = (terrain.ny() - 1) * h + radius + h;
  const double qx = std::clamp(p_W.x() - terrain.origin().x(), -(radius + h), x_far);
  const double qy = std::clamp(p_W.y() - terrain.origin().y(), -(radius + h), y_far);
  const double qz = p_W.z();

  // Every cell whose footprint comes within `radius` of p, and the walls between them. Rows of
  // up to kRowCache cells keep their surfaces for the walls of the next row.
  const double inv_h = 1.0 / h;
  const int i0 = static_cast<int>(std::floor((qx - radius) * inv_h));
  const int i1 = static_cast<int>(std::floor((qx + radius) * inv_h));
  const int j0 = static_cast<int>(std::floor((qy - radius) * inv_h));
  const int j1 = static_cast<int>(std::floor((qy + radius) * inv_h));
  const bool cache_rows = i1 - i0 < kRowCache;
  std::array<CellSurface, kRowCache> row_below;
  double t = 0.0, z = 0.0;
  for (int j = j0; j <= j1; ++j) {
    CellSurface left;
    for (int i = i0; i <= i1; ++i) {
      const CellSurface s = SurfaceOf(terrain, i, j);
      const Vec3 q(qx - i * h, qy - j * h, qz);  // p in the cell's local metres
      OfferTop(s, h, q, &best);
      // Wall on the cell's low-x edge (plane X = 0, along Y), against cell (i-1, j).
      if (i > i0 &&
          WallNearest(q.x(), q.y(), qz, h, left.z10, left.z11, s.z00, s.z01, best.dist2, &t, &z)) {
        Offer(q.x(), q.y() - t, qz - z, &best);
      }
      // Wall on the cell's low-y edge (plane Y = 0, along X), against cell (i, j-1).
      if (j > j0) {
        const CellSurface below = cache_rows ? row_below[i - i0] : SurfaceOf(terrain, i, j - 1);
        if (WallNearest(q.y(), q.x(), qz, h, below.z01, below.z11, s.z00, s.z10, best.dist2, &t,
                        &z)) {
          Offer(q.x() - t, q.y(), qz - z, &best);
        }
      }
      if (cache_rows) row_below[i - i0] = s;
      left = s;
    }
  }

  const double dist = best.delta.norm();
  out.distance = inside ? -dist : dist;
  out.p_W = p_W - best.delta;
  if (dist > kTinyDistance) {
    out.n_W = (inside ? -1.0 / dist : 1.0 / dist) * best.delta;
  } else {
    out.n_W = terrain.Normal(p_W.x(), p_W.y());
  }
  return out;
}

void CollideFeet(const Model& model, const Heightfield& terrain, const Data& data,
                 ContactSet* contacts) {
  const double r = model.foot_radius;
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const Vec3& c = data.p_WF[leg];
    // Speculative margin: the distance the foot can travel in this step (with headroom for the
    // step's acceleration), so that a fast swing cannot pass the surface between two detections.
    const int shank = LegBody(leg, 2);
    const Motion& v_S = data.v_body[shank];
    const double speed = (v_S.lin + v_S.ang.cross(model.foot_offset[leg])).norm();
    const double margin = model.options.contact_margin + 1.5 * model.options.dt * speed;
    const TerrainProximity prox = NearestTerrainPoint(terrain, c, r + margin);
    if (!(prox.distance - r < margin)) continue;  // also drops a non-finite foot (+inf)
    Contact contact;
    contact.body = shank;  // the KFE body
    contact.leg = leg;
    contact.shape = -1;
    contact.n_W = prox.n_W;
    contact.p_W = c - r * prox.n_W;
    contact.depth = r - prox.distance;
    contacts->Add(contact);
  }
}

}  // namespace springbok::engine
