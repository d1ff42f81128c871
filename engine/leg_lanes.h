// Leg lanes: the four legs are identical three-joint chains hanging off the base, so the leg
// passes of the recursive algorithms can run in lockstep, one leg per SIMD lane (four doubles,
// one AVX2 register under -march=native). Lanes is a GCC/Clang vector extension: the arithmetic
// operators act lane by lane, and without AVX the compiler splits it into narrower registers.
// Private to engine/.
#pragma once

#include <cmath>

#include "engine/model.h"
#include "engine/spatial.h"

namespace springbok::engine::lanes {

/// One double per leg, lane l = leg l.
using Lanes = double __attribute__((vector_size(kNumLegs * sizeof(double))));

inline Lanes Broadcast(double x) { return Lanes{x, x, x, x}; }
/// Lanes{f(0), f(1), f(2), f(3)}.
template <typename F>
inline Lanes PerLeg(F&& f) {
  return Lanes{f(0), f(1), f(2), f(3)};
}
/// Sum over the legs.
inline double Sum(Lanes x) { return (x[0] + x[1]) + (x[2] + x[3]); }

/// One 64-bit integer per leg (the masks of comparisons between Lanes).
using IntLanes = long long __attribute__((vector_size(kNumLegs * sizeof(long long))));

/// Lanes with |x| above this take std::sin and std::cos (SinCos).
inline constexpr double kSinCosRange = 10.0;

/// The sine and cosine of every lane, within 3e-16 of the exact values (tests/engine/
/// kinematics_test.cc: against std::sin and std::cos). When every |x| <= kSinCosRange (joint
/// angles: ANYmal's limits are +-3 pi), all four lanes at once: x = k pi/2 + r with k the nearest
/// integer to x 2/pi and r = (x - k P) - k p, P = double(pi/2) (its three lowest bits are zero,
/// so k P is exact for |k| <= 7 and x - k P exact by Sterbenz's lemma), p = double(pi/2 - P);
/// the Taylor polynomials of degree 15 and 16 on |r| <= pi/4 (their remainders are below 5e-17);
/// the quadrant k mod 4 picks and signs them. Otherwise (a lane beyond the range, or NaN)
/// std::sin and std::cos lane by lane. The twelve scalar pairs of ForwardKinematics were 4 % of
/// the flat bench's step.
inline void SinCos(Lanes x, Lanes* s, Lanes* c) {
  const Lanes ax = x < 0.0 ? -x : x;
  const IntLanes in_range = ax <= kSinCosRange;
  if (!(in_range[0] && in_range[1] && in_range[2] && in_range[3])) {
    for (int l = 0; l < kNumLegs; ++l) {
      (*s)[l] = std::sin(x[l]);
      (*c)[l] = std::cos(x[l]);
    }
    return;
  }
  constexpr double kTwoOverPi = 0.6366197723675814;
  constexpr double kPio2 = 1.5707963267948966;         // 0x3ff921fb54442d18
  constexpr double kPio2Rest = 6.123233995736766e-17;  // pi/2 - kPio2
  constexpr double kRound = 6755399441055744.0;        // 1.5 * 2^52: x + kRound - kRound rounds x
  const Lanes k = (x * kTwoOverPi + kRound) - kRound;
  const Lanes r = (x - k * kPio2) - k * kPio2Rest;
  const Lanes z = r * r;
  const Lanes sin_r =
      r + r * z *
              (-1.0 / 6.0 +
               z * (1.0 / 120.0 +
                    z * (-1.0 / 5040.0 +
                         z * (1.0 / 362880.0 +
                              z * (-1.0 / 39916800.0 +
                                   z * (1.0 / 6227020800.0 + z * (-1.0 / 1307674368000.0)))))));
  const Lanes cos_r =
      1.0 - 0.5 * z +
      z * z *
          (1.0 / 24.0 + z * (-1.0 / 720.0 +
                             z * (1.0 / 40320.0 + z * (-1.0 / 3628800.0 +
                                                       z * (1.0 / 479001600.0 +
                                                            z * (-1.0 / 87178291200.0 +
                                                                 z * (1.0 / 20922789888000.0)))))));
  // Quadrant q = k mod 4: (sin, cos) = (s, c), (c, -s), (-s, -c), (-c, s) for q = 0 .. 3.
  const IntLanes q = __builtin_convertvector(k, IntLanes);
  const IntLanes odd = (q & 1) != 0;
  const Lanes sin_x = odd ? cos_r : sin_r;
  const Lanes cos_x = odd ? sin_r : cos_r;
  *s = (q & 2) != 0 ? -sin_x : sin_x;
  *c = ((q + 1) & 2) != 0 ? -cos_x : cos_x;
}

/// A 3-vector per leg.
struct Vec3L {
  Lanes x, y, z;
};

inline Vec3L Broadcast(const Vec3& a) {
  return {Broadcast(a.x()), Broadcast(a.y()), Broadcast(a.z())};
}
/// The Vec3 f(l) of each leg l.
template <typename F>
inline Vec3L PerLeg3(F&& f) {
  const Vec3& a0 = f(0);
  const Vec3& a1 = f(1);
  const Vec3& a2 = f(2);
  const Vec3& a3 = f(3);
  return {Lanes{a0.x(), a1.x(), a2.x(), a3.x()}, Lanes{a0.y(), a1.y(), a2.y(), a3.y()},
          Lanes{a0.z(), a1.z(), a2.z(), a3.z()}};
}
/// Leg l's vector.
inline Vec3 Lane(const Vec3L& a, int l) { return {a.x[l], a.y[l], a.z[l]}; }
inline Vec3 Sum(const Vec3L& a) { return {Sum(a.x), Sum(a.y), Sum(a.z)}; }

inline Vec3L operator+(const Vec3L& a, const Vec3L& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3L operator-(const Vec3L& a, const Vec3L& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3L operator*(const Vec3L& a, Lanes s) { return {a.x * s, a.y * s, a.z * s}; }
inline Lanes Dot(const Vec3L& a, const Vec3L& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3L Cross(const Vec3L& a, const Vec3L& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

/// A 3x3 matrix per leg, m[r][c].
struct Mat3L {
  Lanes m[3][3];
};

/// The Mat3 f(l) of each leg l.
template <typename F>
inline Mat3L PerLeg33(F&& f) {
  const Mat3& a0 = f(0);
  const Mat3& a1 = f(1);
  const Mat3& a2 = f(2);
  const Mat3& a3 = f(3);
  Mat3L out;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.m[r][c] = Lanes{a0(r, c), a1(r, c), a2(r, c), a3(r, c)};
  }
  return out;
}
inline Vec3L operator*(const Mat3L& A, const Vec3L& b) {
  return {A.m[0][0] * b.x + A.m[0][1] * b.y + A.m[0][2] * b.z,
          A.m[1][0] * b.x + A.m[1][1] * b.y + A.m[1][2] * b.z,
          A.m[2][0] * b.x + A.m[2][1] * b.y + A.m[2][2] * b.z};
}
/// A^T b.
inline Vec3L TransposeTimes(const Mat3L& A, const Vec3L& b) {
  return {A.m[0][0] * b.x + A.m[1][0] * b.y + A.m[2][0] * b.z,
          A.m[0][1] * b.x + A.m[1][1] * b.y + A.m[2][1] * b.z,
          A.m[0][2] * b.x + A.m[1][2] * b.y + A.m[2][2] * b.z};
}

/// The same matrix in every lane.
inline Mat3L Broadcast(const Mat3& a) {
  Mat3L out;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.m[r][c] = Broadcast(a(r, c));
  }
  return out;
}
inline Mat3L operator*(const Mat3L& A, const Mat3L& B) {
  Mat3L out;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      out.m[r][c] = A.m[r][0] * B.m[0][c] + A.m[r][1] * B.m[1][c] + A.m[r][2] * B.m[2][c];
    }
  }
  return out;
}
/// Writes leg l's vector and matrix.
inline void StoreLane(const Vec3L& a, int l, Vec3* out) { *out = Lane(a, l); }
inline void StoreLane(const Mat3L& a, int l, Mat3* out) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) (*out)(r, c) = a.m[r][c][l];
  }
}

/// A symmetric 3x3 matrix per leg, its upper triangle.
struct Sym3L {
  Lanes xx, yy, zz, xy, xz, yz;
};

inline Vec3L operator*(const Sym3L& A, const Vec3L& b) {
  return {A.xx * b.x + A.xy * b.y + A.xz * b.z, A.xy * b.x + A.yy * b.y + A.yz * b.z,
          A.xz * b.x + A.yz * b.y + A.zz * b.z};
}

inline Sym3L operator+(const Sym3L& a, const Sym3L& b) {
  return {a.xx + b.xx, a.yy + b.yy, a.zz + b.zz, a.xy + b.xy, a.xz + b.xz, a.yz + b.yz};
}
/// Leg l's matrix.
inline Mat3 Lane(const Sym3L& a, int l) {
  Mat3 out;
  out << a.xx[l], a.xy[l], a.xz[l], a.xy[l], a.yy[l], a.yz[l], a.xz[l], a.yz[l], a.zz[l];
  return out;
}

/// Sum over the legs.
inline Mat3 Sum(const Sym3L& a) {
  const double xy = Sum(a.xy), xz = Sum(a.xz), yz = Sum(a.yz);
  Mat3 out;
  out << Sum(a.xx), xy, xz, xy, Sum(a.yy), yz, xz, yz, Sum(a.zz);
  return out;
}

/// A rigid (or composite) spatial inertia per leg, as engine::Inertia: mass, first moment, and
/// rotational inertia about the frame origin.
struct InertiaL {
  Lanes mass;
  Vec3L h;
  Sym3L I_o;
};

/// The Inertia f(l) of each leg l.
/// The Inertia f(l) of each leg l.
template <typename F>
inline InertiaL PerLegInertia(F&& f) {
  const Inertia* I[kNumLegs] = {&f(0), &f(1), &f(2), &f(3)};
  auto lane = [&I](int r, int c) {
    return Lanes{I[0]->I_o(r, c), I[1]->I_o(r, c), I[2]->I_o(r, c), I[3]->I_o(r, c)};
  };
  return {Lanes{I[0]->mass, I[1]->mass, I[2]->mass, I[3]->mass},
          {Lanes{I[0]->h.x(), I[1]->h.x(), I[2]->h.x(), I[3]->h.x()},
           Lanes{I[0]->h.y(), I[1]->h.y(), I[2]->h.y(), I[3]->h.y()},
           Lanes{I[0]->h.z(), I[1]->h.z(), I[2]->h.z(), I[3]->h.z()}},
          {lane(0, 0), lane(1, 1), lane(2, 2), lane(0, 1), lane(0, 2), lane(1, 2)}};
}
inline InertiaL operator+(const InertiaL& a, const InertiaL& b) {
  return {a.mass + b.mass, a.h + b.h, a.I_o + b.I_o};
}

/// engine::Act(X_AB, I_B) per leg, X_AB = (R, p): with h_r = R h,
///   I_o' = R I_o R^T - (p h'^T + h_r p^T) + (2 h_r . p + m p . p) 1,  h' = h_r + m p.
inline InertiaL Act(const Mat3L& R, const Vec3L& p, const InertiaL& I) {
  const Lanes m = I.mass;
  const Vec3L h_r = R * I.h;
  const Vec3L h_A = h_r + p * m;
  // T = R I_o row by row ((R I_o)_r. = I_o R_r. as I_o is symmetric), then T R^T.
  Mat3L T;
  for (int r = 0; r < 3; ++r) {
    const Vec3L t = I.I_o * Vec3L{R.m[r][0], R.m[r][1], R.m[r][2]};
    T.m[r][0] = t.x;
    T.m[r][1] = t.y;
    T.m[r][2] = t.z;
  }
  const Lanes pv[3] = {p.x, p.y, p.z};
  const Lanes ha[3] = {h_A.x, h_A.y, h_A.z};
  const Lanes hr[3] = {h_r.x, h_r.y, h_r.z};
  auto entry = [&](int r, int c) {
    return T.m[r][0] * R.m[c][0] + T.m[r][1] * R.m[c][1] + T.m[r][2] * R.m[c][2] - pv[r] * ha[c] -
           hr[r] * pv[c];
  };
  const Lanes d = 2.0 * Dot(h_r, p) + m * Dot(p, p);
  return {
      m,
      h_A,
      {entry(0, 0) + d, entry(1, 1) + d, entry(2, 2) + d, entry(0, 1), entry(0, 2), entry(1, 2)}};
}

/// A spatial vector per leg (motion or force), linear part first (engine/spatial.h).
struct Spatial6L {
  Vec3L lin, ang;
};

inline Spatial6L Broadcast(const Vec3& lin, const Vec3& ang) {
  return {Broadcast(lin), Broadcast(ang)};
}
inline Spatial6L operator+(const Spatial6L& a, const Spatial6L& b) {
  return {a.lin + b.lin, a.ang + b.ang};
}
inline Spatial6L operator*(const Spatial6L& a, Lanes s) { return {a.lin * s, a.ang * s}; }
inline Spatial6L& operator+=(Spatial6L& a, const Spatial6L& b) { return a = a + b; }
inline Lanes Dot(const Spatial6L& a, const Spatial6L& b) {
  return Dot(a.lin, b.lin) + Dot(a.ang, b.ang);
}
/// Motion cross motion (Featherstone eq. 2.31).
inline Spatial6L CrossMotion(const Spatial6L& m1, const Spatial6L& m2) {
  return {Cross(m1.ang, m2.lin) + Cross(m1.lin, m2.ang), Cross(m1.ang, m2.ang)};
}
/// Motion cross force (Featherstone eq. 2.32).
inline Spatial6L CrossForce(const Spatial6L& m, const Spatial6L& f) {
  return {Cross(m.ang, f.lin), Cross(m.ang, f.ang) + Cross(m.lin, f.lin)};
}

/// Momentum I m per leg, as Inertia::operator*: f = m v - h x w, n = I_o w + h x v.
inline Spatial6L operator*(const InertiaL& I, const Spatial6L& m) {
  return {m.lin * I.mass - Cross(I.h, m.ang), I.I_o * m.ang + Cross(I.h, m.lin)};
}

}  // namespace springbok::engine::lanes
