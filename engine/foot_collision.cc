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
// after which it has converged (quadratic convergence: what is left is of the order of the step
// squared over the patch's curvature radius, ~1e-13 m, and the distance, stationary there, is
// exact to rounding; one iteration fewer than stopping at 1e-13), and the step length [m] below
// which a step is taken without the decrease test.
constexpr int kMaxNewtonIterations = 20;
constexpr int kMaxHalvings = 12;
constexpr double kNewtonTolerance = 1e-7;
constexpr double kLocalStep = 1e-7;
static_assert(kLocalStep >= kNewtonTolerance, "NewtonNearest takes a converged step untested");
// A patch is treated as convex for a query point when |z_XY| * max|z - q_z| stays below this
// (f is then strictly convex over the searched box, see NewtonNearest).
constexpr double kConvexityLimit = 0.9;
// Non-convex patches: samples along X, then (unless the best is a box end that is the minimum,
// EndIsMinimum) regula falsi or golden-section iterations in the best bracket until it is
// narrower than kGoldenTolerance [m] (the distance, stationary there, is then exact to ~1e-18 m;
// at most kGoldenIterations, 0.618^60 of a bracket for golden section).
constexpr int kRuledSamples = 16;
constexpr int kGoldenIterations = 60;
constexpr double kGoldenTolerance = 1e-9;
// Cells per window row whose high-y edges are kept for the next row's walls.
constexpr int kRowCache = 8;
// Below this distance [m] the direction to the nearest point is noise: use the surface normal.
constexpr double kTinyDistance = 1e-10;
// A point within this of a feature [m] lies on it (NearestTerrainFeatures' local-minimum test;
// the features' nearest points are exact to ~1e-13 m).
constexpr double kOnFeatureTolerance = 1e-9;
// Feature points collected per query before the selection (the farthest dropped beyond): a
// window of 3 x 3 cells has 9 tops and 12 walls.
constexpr int kMaxFeatureCandidates = 24;
// SegmentClearOfTerrain: a cell whose planes cannot prove the segment clear is split into
// quarters, at most this many times.
constexpr int kClearanceHalvings = 1;
// Two contacts of a foot whose normals are within 15 degrees are one constraint for the solver
// (their sphere points are within 2 r sin 7.5 deg = 7.8 mm): the farther is dropped.
constexpr double kDuplicateNormalCos = 0.9659258262890683;  // cos 15 deg

// Corner heights [m] of the surface of cell (i, j), for any (i, j): cells outside the grid are
// the border continued by clamping exactly as Height() continues it (smooth: vertex indices
// clamped; blocky: the top of the clamped cell). All four are equal for a blocky cell.
// No default member initialisers (SurfaceOf sets every field), so that the buffers holding them
// (FeatureSink's candidates, 3 KB, and VisitFeatures' row cache) are not filled on every query.
// With the capsule scan's buffers and MassMatrix's zeroing (engine/crba.cc) that was 3 % of a
// rough step and 1 % of a flat one (a fixed-work single-robot run, pinned, median of 7 pairs).
struct CellSurface {
  bool flat;  // constant height (a blocky top or a level smooth cell)
  double z00, z10, z01, z11;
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
      s.flat = true;
      return s;
    }
    s.z10 = z[1];
    s.z01 = z[nx];
    s.z11 = z[nx + 1];
  } else if (terrain.CellMode(i, j) == Interpolation::kBlocky) {
    s.z00 = s.z10 = s.z01 = s.z11 =
        terrain.VertexHeight(std::clamp(i, 0, nx - 2), std::clamp(j, 0, terrain.ny() - 2));
    s.flat = true;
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
    // A full step below the tolerance is the last: taken without evaluating f (as the loop below
    // would take it, without the decrease test).
    double Xn = std::clamp(X + dx, box.x0, box.x1), Yn = std::clamp(Y + dy, box.y0, box.y1);
    if (std::abs(Xn - X) + std::abs(Yn - Y) < kNewtonTolerance) {
      X = Xn;
      Y = Yn;
      break;
    }
    double fn = Dist2(s, q, Xn, Yn);
    bool accepted = fn <= f;
    double alpha = 1.0;
    for (int k = 1; k < kMaxHalvings && !accepted; ++k) {
      alpha *= 0.5;
      Xn = std::clamp(X + alpha * dx, box.x0, box.x1);
      Yn = std::clamp(Y + alpha * dy, box.y0, box.y1);
      fn = Dist2(s, q, Xn, Yn);
      // Near the minimum f changes below its rounding: take the (quadratically converging)
      // Newton step without the decrease test.
      accepted = fn <= f || std::abs(Xn - X) + std::abs(Yn - Y) < kLocalStep;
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

// The minimiser of f over the box when it lies on an edge of the box that faces q (q beyond it
// horizontally), in closed form; false if it does not, or q faces no edge. Along an edge the
// patch is a straight segment, so f is quadratic there and its minimiser along the edge is the
// clamped projection; with f convex over the box (NewtonNearest's condition, the caller's),
// that point is the box's minimiser iff f does not decrease into the box across the edge (the
// KKT conditions). NewtonNearest finds the same point in two iterations: a neighbour cell's
// nearest point mostly lies on its edge shared with the cell under q.
bool FacingEdgeMinimum(const Bilinear& s, const Box& box, const Vec3& q, double* X_out,
                       double* Y_out) {
  // Edge X = x_e (along Y): z = z0 + m Y; inward the X derivative of f must be >= 0 at x0, <= 0
  // at x1. Then the same with the axes swapped.
  if (q.x() < box.x0 || q.x() > box.x1) {
    const double x_e = q.x() < box.x0 ? box.x0 : box.x1;
    const double z0 = s.a + s.b * x_e, m = s.c + s.d * x_e;
    const double Y = std::clamp((q.y() + m * (q.z() - z0)) / (1.0 + m * m), box.y0, box.y1);
    const double gx = (x_e - q.x()) + (z0 + m * Y - q.z()) * (s.b + s.d * Y);
    if (q.x() < box.x0 ? gx >= 0.0 : gx <= 0.0) {
      *X_out = x_e;
      *Y_out = Y;
      return true;
    }
  }
  if (q.y() < box.y0 || q.y() > box.y1) {
    const double y_e = q.y() < box.y0 ? box.y0 : box.y1;
    const double z0 = s.a + s.c * y_e, m = s.b + s.d * y_e;
    const double X = std::clamp((q.x() + m * (q.z() - z0)) / (1.0 + m * m), box.x0, box.x1);
    const double gy = (y_e - q.y()) + (z0 + m * X - q.z()) * (s.c + s.d * X);
    if (q.y() < box.y0 ? gy >= 0.0 : gy <= 0.0) {
      *X_out = X;
      *Y_out = y_e;
      return true;
    }
  }
  return false;
}

// min over Y in [y0, y1] of f(X, Y) at fixed X: the patch's ruling at X is a straight segment
// (X, Y, z0 + m Y), so its closest point is the clamped projection. *dphi is half the derivative
// of that minimum phi(X) = f(X, Y*(X)): d/dX f at (X, Y*) (Y* is stationary in Y or held at a
// bound), (X - q_x) + (z - q_z) z_X.
double RuledDist2(const Bilinear& s, const Box& box, const Vec3& q, double X, double* Y,
                  double* dphi) {
  const double z0 = s.a + s.b * X;
  const double m = s.c + s.d * X;
  *Y = std::clamp((q.y() + m * (q.z() - z0)) / (1.0 + m * m), box.y0, box.y1);
  *dphi = (X - q.x()) + (s.Z(X, *Y) - q.z()) * (s.b + s.d * *Y);
  return Dist2(s, q, X, *Y);
}

// Whether RuledNearest's best sample k, an end of the box, is the minimum: phi rises into the box
// from it (phi' >= 0 at the low end, <= 0 at the high end, also at the next sample) and the cubic
// Hermite interpolant of (phi, phi') over that interval has no stationary point inside (no dip
// narrower than the samples' spacing). The nearest point of a cell is often on its edge with a
// neighbour: golden section then spent ~34 evaluations converging onto the end (on the rough
// bench every golden-section call was such an end, about half of all RuledNearest calls).
// value, slope: phi and phi' / 2 at the samples; step: their spacing.
bool EndIsMinimum(int k, const std::array<double, kRuledSamples + 1>& value,
                  const std::array<double, kRuledSamples + 1>& slope, double step) {
  if (k != 0 && k != kRuledSamples) return false;
  // The interval from the end into the box, parametrised by s in [0, 1] from the end: dphi/ds =
  // 2 slope step (slope holds phi' / 2), its sign turned at the high end.
  const int k1 = k == 0 ? 1 : kRuledSamples - 1;
  const double sign = k == 0 ? 2.0 * step : -2.0 * step;
  const double p0 = value[k], p1 = value[k1], m0 = sign * slope[k], m1 = sign * slope[k1];
  if (!(m0 >= 0.0 && m1 >= 0.0)) return false;
  // The Hermite interpolant's derivative a s^2 + b s + c: no root in (0, 1).
  const double a = 6.0 * (p0 - p1) + 3.0 * (m0 + m1), b = 6.0 * (p1 - p0) - 4.0 * m0 - 2.0 * m1;
  const double c = m0;
  const auto root_inside = [](double r) { return r > 0.0 && r < 1.0; };
  if (a == 0.0) return !(b != 0.0 && root_inside(-c / b));
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return true;
  const double sq = std::sqrt(disc);
  return !root_inside((-b - sq) / (2.0 * a)) && !root_inside((-b + sq) / (2.0 * a));
}

// Non-convex case (the point is beyond a focal distance of a strongly twisted patch): minimise
// the exact 1-D function phi(X) = min_Y f(X, Y) over [x0, x1] by sampling, then in the best
// sample's bracket by Illinois regula falsi on phi' when phi' changes sign across it
// (superlinear: about 6 evaluations); a best sample at an end of the box that EndIsMinimum
// confirms is the answer; else (no sign change) golden section. The best point seen is kept.
void RuledNearest(const Bilinear& s, const Box& box, const Vec3& q, double* X_out, double* Y_out) {
  const double step = (box.x1 - box.x0) / kRuledSamples;
  const auto sample = [&](int k) { return k == kRuledSamples ? box.x1 : box.x0 + k * step; };
  double Y = 0.0, dphi = 0.0;
  int best_k = 0;
  double best_f = std::numeric_limits<double>::infinity();
  std::array<double, kRuledSamples + 1> value, slope;
  for (int k = 0; k <= kRuledSamples; ++k) {
    const double f = RuledDist2(s, box, q, sample(k), &Y, &slope[k]);
    value[k] = f;
    if (f < best_f) {
      best_f = f;
      best_k = k;
    }
  }
  double best_x = sample(best_k);
  const int k_lo = std::max(best_k - 1, 0), k_hi = std::min(best_k + 1, kRuledSamples);
  double lo = sample(k_lo), hi = sample(k_hi);
  double d_lo = slope[k_lo], d_hi = slope[k_hi];
  if (d_lo < 0.0 && d_hi > 0.0) {
    int side = 0;  // which end the last iteration moved: -1 lo, +1 hi
    for (int it = 0; it < kGoldenIterations && hi - lo > kGoldenTolerance; ++it) {
      const double w = hi - lo;
      const double x = std::clamp(lo - d_lo * w / (d_hi - d_lo), lo + 1e-3 * w, hi - 1e-3 * w);
      const double f = RuledDist2(s, box, q, x, &Y, &dphi);
      if (f < best_f) {
        best_f = f;
        best_x = x;
      }
      if (dphi == 0.0) break;
      if (dphi < 0.0) {
        lo = x;
        d_lo = dphi;
        if (side == -1) d_hi *= 0.5;
        side = -1;
      } else {
        hi = x;
        d_hi = dphi;
        if (side == +1) d_lo *= 0.5;
        side = +1;
      }
    }
  } else if (!EndIsMinimum(best_k, value, slope, step)) {
    constexpr double kInvPhi = 0.6180339887498949;  // (sqrt(5) - 1) / 2
    double x1 = hi - kInvPhi * (hi - lo), x2 = lo + kInvPhi * (hi - lo);
    double f1 = RuledDist2(s, box, q, x1, &Y, &dphi), f2 = RuledDist2(s, box, q, x2, &Y, &dphi);
    for (int it = 0; it < kGoldenIterations && hi - lo > kGoldenTolerance; ++it) {
      if (f1 < f2) {
        hi = x2;
        x2 = x1;
        f2 = f1;
        x1 = hi - kInvPhi * (hi - lo);
        f1 = RuledDist2(s, box, q, x1, &Y, &dphi);
      } else {
        lo = x1;
        x1 = x2;
        f1 = f2;
        x2 = lo + kInvPhi * (hi - lo);
        f2 = RuledDist2(s, box, q, x2, &Y, &dphi);
      }
    }
    if (f1 < best_f) {
      best_x = x1;
      best_f = f1;
    }
    if (f2 < best_f) best_x = x2;
  }
  RuledDist2(s, box, q, best_x, &Y, &dphi);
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
  // A bilinear function takes its extremes over a rectangle at the corners: the box's height
  // range gives a tighter bound than the cell's, and the largest |z - q_z| for the convexity test.
  const double z00 = patch.Z(box.x0, box.y0), z10 = patch.Z(box.x1, box.y0);
  const double z01 = patch.Z(box.x0, box.y1), z11 = patch.Z(box.x1, box.y1);
  const double box_lo = std::min(std::min(z00, z10), std::min(z01, z11));
  const double box_hi = std::max(std::max(z00, z10), std::max(z01, z11));
  const double ez_box = OutsideBy(q.z(), box_lo, box_hi);
  if (ex * ex + ey * ey + ez_box * ez_box >= best->dist2) return;
  const double e_max = std::max(box_hi - q.z(), q.z() - box_lo);
  double X = 0.0, Y = 0.0;
  if (std::abs(patch.d) * e_max < kConvexityLimit) {
    if (!FacingEdgeMinimum(patch, box, q, &X, &Y)) NewtonNearest(patch, box, q, &X, &Y);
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

// The terrain near a query point, in the window's coordinates: metres relative to vertex (0, 0),
// the point moved in from far beyond the border as NearestTerrainPoint explains.
struct Window {
  double h = 0.0;                      // cell size (m)
  double qx = 0.0, qy = 0.0;           // the query point (m)
  double qz = 0.0;                     // its height (m, absolute)
  int i0 = 0, i1 = 0, j0 = 0, j1 = 0;  // cells whose footprint comes within the radius
};

Window WindowAround(const Heightfield& terrain, const Vec3& p_W, double radius) {
  Window w;
  w.h = terrain.cell_size();
  // Past the border the terrain does not vary across it, so a point farther out than the search
  // window is moved in to just beyond the border: distances and offsets are unchanged and cell
  // indices stay small.
  const double x_far = (terrain.nx() - 1) * w.h + radius + w.h;
  const double y_far = (terrain.ny() - 1) * w.h + radius + w.h;
  w.qx = std::clamp(p_W.x() - terrain.origin().x(), -(radius + w.h), x_far);
  w.qy = std::clamp(p_W.y() - terrain.origin().y(), -(radius + w.h), y_far);
  w.qz = p_W.z();
  const double inv_h = 1.0 / w.h;
  w.i0 = static_cast<int>(std::floor((w.qx - radius) * inv_h));
  w.i1 = static_cast<int>(std::floor((w.qx + radius) * inv_h));
  w.j0 = static_cast<int>(std::floor((w.qy - radius) * inv_h));
  w.j1 = static_cast<int>(std::floor((w.qy + radius) * inv_h));
  return w;
}

// One surface feature (file comment): the top of cell (i, j), or the wall on its low-x edge
// (plane x = i h, along y over the cell) or on its low-y edge (plane y = j h, along x).
// No default member initialisers (as CellSurface): VisitFeatures value-initialises its one.
struct Feature {
  enum class Kind { kTop, kWallX, kWallY };
  Kind kind;
  int i, j;
  CellSurface top;            // kTop
  double la0, la1, lb0, lb1;  // walls: the two edge height lines
};

// Calls sink->Top(feature, q) for the top of every cell of the window and sink->Wall(feature,
// perp, qt, q) for the walls between them (q: the query in the cell's local metres; perp, qt:
// its offset from the wall's plane and its coordinate along the wall). Rows of up to kRowCache
// cells keep their high-y edge heights for the walls of the next row.
template <typename Sink>
void VisitFeatures(const Heightfield& terrain, const Window& w, Sink* sink) {
  const double h = w.h;
  // Neighbouring smooth cells share their edge's vertices, so a terrain of smooth cells only has
  // no walls: only the tops are visited (the walls' tests, each of which found none, and their
  // bookkeeping were 4.4 % of the rough probe's instructions; the same results).
  if (terrain.all_smooth()) {
    Feature f{};
    f.kind = Feature::Kind::kTop;
    const int nx = terrain.nx();
    const bool in_grid = w.i0 >= 0 && w.j0 >= 0 && w.i1 < nx - 1 && w.j1 < terrain.ny() - 1;
    for (int j = w.j0; j <= w.j1; ++j) {
      for (int i = w.i0; i <= w.i1; ++i) {
        // SurfaceOf's in-grid reads for a smooth cell, without its tests. Kept a copy: sharing
        // one helper with SurfaceOf cost 0.5 % more rough-probe instructions and changed the
        // stairs probe's bits (GCC inlined and contracted differently).
        if (in_grid) {
          const double* z = terrain.heights().data() + static_cast<std::size_t>(j) * nx + i;
          f.top.z00 = z[0];
          f.top.z10 = z[1];
          f.top.z01 = z[nx];
          f.top.z11 = z[nx + 1];
          f.top.flat = f.top.z00 == f.top.z10 && f.top.z00 == f.top.z01 && f.top.z00 == f.top.z11;
        } else {
          f.top = SurfaceOf(terrain, i, j);
        }
        f.i = i;
        f.j = j;
        sink->Top(f, Vec3(w.qx - i * h, w.qy - j * h, w.qz));
      }
    }
    return;
  }
  const bool cache_rows = w.i1 - w.i0 < kRowCache;
  // The high-y edge heights (z01, z11) of the row below, and the high-x ones (z10, z11) of the
  // cell to the left: the walls need only those.
  std::array<std::array<double, 2>, kRowCache> row_below;
  Feature f{};
  for (int j = w.j0; j <= w.j1; ++j) {
    double left_z10 = 0.0, left_z11 = 0.0;
    for (int i = w.i0; i <= w.i1; ++i) {
      // Built in place and read field by field: a copy of a freshly written CellSurface reads it
      // back with wider loads than its fields were stored with, which stalls on store forwarding
      // (the instruction after such a copy drew a third of NearestTerrainPoint's own samples on
      // the rough bench; without the copies the rough probe runs 3 % faster, the same bits).
      f.top = SurfaceOf(terrain, i, j);
      const CellSurface& s = f.top;
      const Vec3 q(w.qx - i * h, w.qy - j * h, w.qz);  // p in the cell's local metres
      f.i = i;
      f.j = j;
      f.kind = Feature::Kind::kTop;
      sink->Top(f, q);
      // Wall on the cell's low-x edge (plane X = 0, along Y), against cell (i-1, j).
      if (i > w.i0) {
        f.kind = Feature::Kind::kWallX;
        f.la0 = left_z10;
        f.la1 = left_z11;
        f.lb0 = s.z00;
        f.lb1 = s.z01;
        sink->Wall(f, q.x(), q.y(), q);
      }
      // Wall on the cell's low-y edge (plane Y = 0, along X), against cell (i, j-1).
      if (j > w.j0) {
        f.kind = Feature::Kind::kWallY;
        if (cache_rows) {
          f.la0 = row_below[i - w.i0][0];
          f.la1 = row_below[i - w.i0][1];
        } else {
          const CellSurface below = SurfaceOf(terrain, i, j - 1);
          f.la0 = below.z01;
          f.la1 = below.z11;
        }
        f.lb0 = s.z00;
        f.lb1 = s.z10;
        sink->Wall(f, q.y(), q.x(), q);
      }
      if (cache_rows) row_below[i - w.i0] = {s.z01, s.z11};
      left_z10 = s.z10;
      left_z11 = s.z11;
    }
  }
}

// The wall feature's nearest point to q (cell-local), as the offset from it to q, into *best
// when nearer than best->dist2.
void OfferWall(const Feature& f, double h, double perp, double qt, const Vec3& q, Nearest* best) {
  double t = 0.0, z = 0.0;
  if (!WallNearest(perp, qt, q.z(), h, f.la0, f.la1, f.lb0, f.lb1, best->dist2, &t, &z)) return;
  if (f.kind == Feature::Kind::kWallX) {
    Offer(q.x(), q.y() - t, q.z() - z, best);
  } else {
    Offer(q.x() - t, q.y(), q.z() - z, best);
  }
}

// NearestTerrainPoint's sink: the one nearest point, each feature pruned by the best so far.
struct NearestSink {
  double h;
  Nearest best;
  int first_i = 0, first_j = 0;  // the cell offered before the visit (skipped in it)
  void Top(const Feature& f, const Vec3& q) {
    if (f.i == first_i && f.j == first_j) return;
    OfferTop(f.top, h, q, &best);
  }
  void Wall(const Feature& f, double perp, double qt, const Vec3& q) {
    OfferWall(f, h, perp, qt, q, &best);
  }
};

// Whether the window point p lies on feature f (to kOnFeatureTolerance).
bool OnFeature(const Feature& f, double h, const Vec3& p) {
  if (f.kind == Feature::Kind::kTop) {
    const double X = p.x() - f.i * h, Y = p.y() - f.j * h;
    if (X < -kOnFeatureTolerance || X > h + kOnFeatureTolerance || Y < -kOnFeatureTolerance ||
        Y > h + kOnFeatureTolerance) {
      return false;
    }
    const CellSurface& s = f.top;
    double z = s.z00;
    if (!s.flat) {
      const Bilinear patch{s.z00, (s.z10 - s.z00) / h, (s.z01 - s.z00) / h,
                           (s.z11 - s.z10 - s.z01 + s.z00) / (h * h)};
      z = patch.Z(std::clamp(X, 0.0, h), std::clamp(Y, 0.0, h));
    }
    return std::abs(p.z() - z) <= kOnFeatureTolerance;
  }
  const bool along_y = f.kind == Feature::Kind::kWallX;
  const double perp = along_y ? p.x() - f.i * h : p.y() - f.j * h;
  const double t = along_y ? p.y() - f.j * h : p.x() - f.i * h;
  if (std::abs(perp) > kOnFeatureTolerance || t < -kOnFeatureTolerance ||
      t > h + kOnFeatureTolerance) {
    return false;
  }
  const double u = std::clamp(t, 0.0, h) / h;
  const double za = f.la0 + u * (f.la1 - f.la0), zb = f.lb0 + u * (f.lb1 - f.lb0);
  return p.z() >= std::min(za, zb) - kOnFeatureTolerance &&
         p.z() <= std::max(za, zb) + kOnFeatureTolerance;
}

// NearestTerrainFeatures' sink: the nearest point of every feature within the radius (the
// farthest dropped when more than kMaxFeatureCandidates are found).
struct FeatureSink {
  // No default member initialisers: only the first `count` are read, each written by Keep.
  struct Candidate {
    Feature feature;
    double dist2;
    Vec3 delta;  // query minus the feature's nearest point (m)
  };
  double h;
  double radius2;
  std::array<Candidate, kMaxFeatureCandidates> candidates;
  int count = 0;

  void Keep(const Feature& f, const Nearest& found) {
    if (!(found.dist2 < radius2)) return;
    int slot = count;
    if (count < kMaxFeatureCandidates) {
      ++count;
    } else {
      slot = 0;
      for (int k = 1; k < count; ++k) {
        if (candidates[k].dist2 > candidates[slot].dist2) slot = k;
      }
      if (!(found.dist2 < candidates[slot].dist2)) return;
    }
    candidates[slot] = {f, found.dist2, found.delta};
  }
  void Top(const Feature& f, const Vec3& q) {
    Nearest found{radius2, Vec3::Zero()};
    OfferTop(f.top, h, q, &found);
    Keep(f, found);
  }
  void Wall(const Feature& f, double perp, double qt, const Vec3& q) {
    Nearest found{radius2, Vec3::Zero()};
    OfferWall(f, h, perp, qt, q, &found);
    Keep(f, found);
  }
};

// Clips the parameter range [*t0, *t1] of a + t d to the slab lo <= a + t d <= hi; false when
// nothing is left. inv_d: 1 / d (unused for d = 0, where a decides).
bool ClipToSlab(double a, double d, double inv_d, double lo, double hi, double* t0, double* t1) {
  if (d == 0.0) return a >= lo && a <= hi;
  double ta = (lo - a) * inv_d, tb = (hi - a) * inv_d;
  if (ta > tb) std::swap(ta, tb);
  *t0 = std::max(*t0, ta);
  *t1 = std::min(*t1, tb);
  return *t0 <= *t1;
}

// The parameters t in [t0, t1] where a linear function with values e0, e1 at the ends is at most
// `limit`, as [*lo, *hi]; false when there are none.
bool AtMost(double t0, double t1, double e0, double e1, double limit, double* lo, double* hi) {
  if (e0 > limit && e1 > limit) return false;
  *lo = t0;
  *hi = t1;
  if (e0 > limit) {
    *lo = t0 + (limit - e0) / (e1 - e0) * (t1 - t0);
  } else if (e1 > limit) {
    *hi = t0 + (limit - e0) / (e1 - e0) * (t1 - t0);
  }
  return true;
}

// SegmentClearOfTerrain's segment a + t d, t in [0, 1], in metres from vertex (0, 0) (z
// absolute), and the radius.
struct ClearanceQuery {
  double ax, ay, az;
  Vec3 d;
  double inv_dx, inv_dy;  // 1 / d.x, 1 / d.y (0 where those are 0)
  double radius;
};

// Whether the part of the segment within the radius of the square [ox, ox + size] x [oy, oy +
// size], grown by the radius, keeps more than the radius from the column under the bilinear
// patch with corner heights z00, z10, z01, z11 over that square (SegmentClearOfTerrain's
// bound); where the planes cannot prove it, each quarter of the square (a bilinear patch with a
// quarter of the twist) is tried in turn, down to `depth` halvings.
bool PatchClear(const ClearanceQuery& q, double ox, double oy, double size, double z00, double z10,
                double z01, double z11, int depth) {
  const double r = q.radius;
  double t0 = 0.0, t1 = 1.0;
  if (!ClipToSlab(q.ay, q.d.y(), q.inv_dy, oy - r, oy + size + r, &t0, &t1) ||
      !ClipToSlab(q.ax, q.d.x(), q.inv_dx, ox - r, ox + size + r, &t0, &t1)) {
    return true;
  }
  const double z0 = q.az + t0 * q.d.z(), z1 = q.az + t1 * q.d.z();
  const double z_hi = std::max(std::max(z00, z10), std::max(z01, z11));
  if (std::min(z0, z1) - z_hi > r) return true;              // above the highest corner
  if (z00 == z10 && z00 == z01 && z00 == z11) return false;  // that was the plane of its top
  // The two planes z = c + gx X + gy Y (X, Y from the square's corner) through the diagonal
  // along which the patch is convex (header): through corners 00, 10, 11 and 00, 01, 11 when
  // the twist is >= 0, else through 00, 10, 01 and 10, 01, 11.
  const double inv_size = 1.0 / size;
  const bool rising = z11 - z10 - z01 + z00 >= 0.0;
  const double ca = z00, cb = rising ? z00 : z01 + z10 - z11;
  const double gxa = (z10 - z00) * inv_size, gya = (rising ? z11 - z10 : z01 - z00) * inv_size;
  const double gxb = (z11 - z01) * inv_size, gyb = (rising ? z01 - z00 : z11 - z10) * inv_size;
  const double X0 = q.ax + t0 * q.d.x() - ox, Y0 = q.ay + t0 * q.d.y() - oy;
  const double X1 = q.ax + t1 * q.d.x() - ox, Y1 = q.ay + t1 * q.d.y() - oy;
  // Heights above each plane, against the radius scaled to a perpendicular clearance: the
  // parameters where each plane fails to clear it are an interval; the part clears if they do not
  // meet.
  double lo_a, hi_a, lo_b, hi_b;
  if (!AtMost(t0, t1, z0 - (ca + gxa * X0 + gya * Y0), z1 - (ca + gxa * X1 + gya * Y1),
              r * std::sqrt(1.0 + gxa * gxa + gya * gya), &lo_a, &hi_a) ||
      !AtMost(t0, t1, z0 - (cb + gxb * X0 + gyb * Y0), z1 - (cb + gxb * X1 + gyb * Y1),
              r * std::sqrt(1.0 + gxb * gxb + gyb * gyb), &lo_b, &hi_b) ||
      std::max(lo_a, lo_b) > std::min(hi_a, hi_b)) {
    return true;
  }
  if (depth == 0) return false;
  // The quarters: the patch's heights at the edges' midpoints and the centre.
  const double half = 0.5 * size;
  const double zb = 0.5 * (z00 + z10), zt = 0.5 * (z01 + z11);  // bottom, top edge
  const double zl = 0.5 * (z00 + z01), zr = 0.5 * (z10 + z11);  // left, right edge
  const double zc = 0.5 * (zb + zt);
  return PatchClear(q, ox, oy, half, z00, zb, zl, zc, depth - 1) &&
         PatchClear(q, ox + half, oy, half, zb, z10, zc, zr, depth - 1) &&
         PatchClear(q, ox, oy + half, half, zl, zc, z01, zt, depth - 1) &&
         PatchClear(q, ox + half, oy + half, half, zc, zr, zt, z11, depth - 1);
}

}  // namespace

bool SegmentClearOfTerrain(const Heightfield& terrain, const Vec3& a_W, const Vec3& b_W,
                           double radius) {
  if (!a_W.allFinite() || !b_W.allFinite() || !(radius >= 0.0)) return false;
  const double h = terrain.cell_size(), inv_h = 1.0 / h;
  const Vec3 d = b_W - a_W;
  const ClearanceQuery q{
      a_W.x() - terrain.origin().x(),   a_W.y() - terrain.origin().y(),   a_W.z(), d,
      d.x() != 0.0 ? 1.0 / d.x() : 0.0, d.y() != 0.0 ? 1.0 / d.y() : 0.0, radius};
  const double fi0 = std::floor((q.ax + std::min(d.x(), 0.0) - radius) * inv_h);
  const double fi1 = std::floor((q.ax + std::max(d.x(), 0.0) + radius) * inv_h);
  const double fj0 = std::floor((q.ay + std::min(d.y(), 0.0) - radius) * inv_h);
  const double fj1 = std::floor((q.ay + std::max(d.y(), 0.0) + radius) * inv_h);
  // Far beyond the grid the cell indices would not fit an int: no certificate there.
  constexpr double kIndexLimit = 1e9;
  if (!(std::abs(fi0) < kIndexLimit && std::abs(fi1) < kIndexLimit && std::abs(fj0) < kIndexLimit &&
        std::abs(fj1) < kIndexLimit) ||
      (fi1 - fi0 + 1.0) * (fj1 - fj0 + 1.0) > kMaxClearanceCells) {
    return false;
  }
  for (int j = static_cast<int>(fj0); j <= static_cast<int>(fj1); ++j) {
    for (int i = static_cast<int>(fi0); i <= static_cast<int>(fi1); ++i) {
      const CellSurface s = SurfaceOf(terrain, i, j);
      if (!PatchClear(q, i * h, j * h, h, s.z00, s.z10, s.z01, s.z11, kClearanceHalvings)) {
        return false;
      }
    }
  }
  return true;
}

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
  if (terrain.min_height() == terrain.max_height()) {  // level everywhere: it is the nearest
    out.distance = vertical;
    out.p_W = p_W - Vec3(0.0, 0.0, vertical);
    out.n_W = Vec3::UnitZ();
    return out;
  }
  const bool inside = vertical < 0.0;
  const double cap = inside ? std::max(max_distance, kDeepSearchCells * h) : max_distance;
  const double radius = std::min(std::abs(vertical), cap);
  // Only points closer than the vertical one and within the cap can matter: cells that cannot
  // beat both are skipped (the vertical point is kept when none does). Every cell whose
  // footprint comes within `radius` of p is visited, and the walls between them.
  NearestSink sink{h, Nearest{radius * radius, Vec3(0.0, 0.0, vertical)}};
  const Window w = WindowAround(terrain, p_W, radius);
  // The top of the cell under p first: it usually holds the nearest point, and the tighter bound
  // lets the other cells be skipped by their lower bounds.
  sink.first_i = static_cast<int>(std::floor(w.qx / h));
  sink.first_j = static_cast<int>(std::floor(w.qy / h));
  const Vec3 q_first(w.qx - sink.first_i * h, w.qy - sink.first_j * h, w.qz);
  OfferTop(SurfaceOf(terrain, sink.first_i, sink.first_j), h, q_first, &sink.best);
  // Every other feature (the other cells' tops, the walls on the cell edges) lies beyond the
  // first cell's footprint: none is nearer than the best so far when the footprint holds the
  // disc of that distance around p, and the visit is skipped (6-8 % of the queries that get
  // here on the rough and stairs throughput benches; the same results, 0.4-0.7 % less time).
  const double inner =
      std::min(std::min(q_first.x(), h - q_first.x()), std::min(q_first.y(), h - q_first.y()));
  if (!(inner > 0.0 && inner * inner >= sink.best.dist2)) VisitFeatures(terrain, w, &sink);
  const Nearest& best = sink.best;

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

int NearestTerrainFeatures(const Heightfield& terrain, const Vec3& p_W, double max_distance,
                           std::array<TerrainProximity, kMaxFeatureContacts>* out) {
  if (!p_W.allFinite()) return 0;
  // Level everywhere (a flat tile): the one feature point is straight below, the answer the
  // level-window check below would reach after reading the window's cells (on the flat probe that
  // was 4.9 % of the step's instructions); inside, the shortest way out is straight up.
  if (terrain.min_height() == terrain.max_height()) {
    const double z = terrain.min_height();
    if (p_W.z() < z) {
      (*out)[0] = NearestTerrainPoint(terrain, p_W, max_distance);
      return 1;
    }
    const double d = p_W.z() - z;
    if (!(d < max_distance)) return 0;
    (*out)[0] = {d, Vec3(p_W.x(), p_W.y(), z), Vec3::UnitZ()};
    return 1;
  }
  const Window w = WindowAround(terrain, p_W, max_distance);
  // A level window (every cell's top flat at one height, so no walls either; most of a flat
  // tile): the one feature point is straight below. Checking costs a few cell reads, less than
  // the search (BM_CollideFeetFlat, four standing feet: 0.25 us with this, 0.90 us with the
  // search below, 0.29 us for the former one-nearest-point search).
  bool level = true;
  const double z_level = SurfaceOf(terrain, w.i0, w.j0).z00;
  for (int j = w.j0; j <= w.j1 && level; ++j) {
    for (int i = w.i0; i <= w.i1 && level; ++i) {
      const CellSurface s = SurfaceOf(terrain, i, j);
      level = s.flat && s.z00 == z_level;
    }
  }
  const bool inside = level ? p_W.z() < z_level : p_W.z() < terrain.Height(p_W.x(), p_W.y());
  // Inside the terrain: the one shortest way out (see the header).
  if (inside) {
    (*out)[0] = NearestTerrainPoint(terrain, p_W, max_distance);
    return 1;
  }
  if (level) {
    const double d = p_W.z() - z_level;
    if (!(d < max_distance)) return 0;
    (*out)[0] = {d, Vec3(p_W.x(), p_W.y(), z_level), Vec3::UnitZ()};
    return 1;
  }
  FeatureSink sink;  // its candidates are not filled (Candidate)
  sink.h = w.h;
  sink.radius2 = max_distance * max_distance;
  sink.count = 0;
  VisitFeatures(terrain, w, &sink);
  auto& cands = sink.candidates;
  // Nearest first (insertion sort: a handful of candidates; stable, so ties keep the visiting
  // order and the result is deterministic).
  for (int k = 1; k < sink.count; ++k) {
    for (int m = k; m > 0 && cands[m].dist2 < cands[m - 1].dist2; --m) {
      std::swap(cands[m], cands[m - 1]);
    }
  }
  std::array<double, kMaxFeatureCandidates> dist;
  for (int k = 0; k < sink.count; ++k) dist[k] = std::sqrt(cands[k].dist2);
  int num_out = 0;
  const Vec3 q(w.qx, w.qy, w.qz);
  for (int k = 0; k < sink.count && num_out < kMaxFeatureContacts; ++k) {
    // Not a local minimum: the point also lies on a feature that has a strictly nearer point.
    const Vec3 p = q - cands[k].delta;
    bool covered = false;
    for (int m = 0; m < k && !covered; ++m) {
      covered = dist[m] < dist[k] - kOnFeatureTolerance && OnFeature(cands[m].feature, w.h, p);
    }
    if (covered) continue;
    TerrainProximity prox;
    prox.distance = dist[k];
    prox.p_W = p_W - cands[k].delta;
    prox.n_W = dist[k] > kTinyDistance ? Vec3(cands[k].delta / dist[k])
                                       : terrain.Normal(prox.p_W.x(), prox.p_W.y());
    // Nearly the same normal as a nearer kept point: a redundant constraint.
    bool redundant = false;
    for (int m = 0; m < num_out && !redundant; ++m) {
      redundant = prox.n_W.dot((*out)[m].n_W) > kDuplicateNormalCos;
    }
    if (redundant) continue;
    (*out)[num_out++] = prox;
  }
  return num_out;
}

double FootSpeed(const Model& model, int leg, const Motion& v_shank) {
  return (v_shank.lin + v_shank.ang.cross(model.foot_offset[leg])).norm();
}

double FootMargin(const Model& model, double speed) {
  return model.options.contact_margin + 1.5 * model.options.dt * speed;
}

void CollideFeet(const Model& model, const Heightfield& terrain, const Data& data,
                 ContactSet* contacts) {
  const double r = model.foot_radius;
  std::array<TerrainProximity, kMaxFeatureContacts> features;
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const Vec3& c = data.p_WF[leg];
    const int shank = LegBody(leg, 2);
    const double margin = FootMargin(model, FootSpeed(model, leg, data.v_body[shank]));
    const int n = NearestTerrainFeatures(terrain, c, r + margin, &features);
    for (int k = 0; k < n; ++k) {
      const TerrainProximity& prox = features[k];
      if (!(prox.distance - r < margin)) continue;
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
}

}  // namespace springbok::engine
