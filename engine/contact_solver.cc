#include "engine/contact_solver.h"

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

#include "engine/arrow_factor.h"
#include "engine/small_dense.h"

namespace springbok::engine {
namespace {

using Mat36 = Eigen::Matrix<double, 3, 6>;

int LegOfBody(int body) { return body == 0 ? -1 : LegOfJoint(body - 1); }

// Rows n, t1, t2 of a right-handed contact frame with normal n.
Mat3 ContactFrame(const Vec3& n) {
  const Vec3 helper = std::abs(n.x()) < 0.57 ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 t1 = n.cross(helper).normalized();
  Mat3 frame;
  frame.row(0) = n;
  frame.row(1) = t1;
  frame.row(2) = n.cross(t1);
  return frame;
}

// Completes a block whose Jb, Jl, leg and rows are set: W, K, G and c_free.
void FinishBlock(const ArrowFactor& factor, const VecV& v_free, ConstraintBlock* blk) {
  Mat36 Y = blk->Jb;
  if (blk->leg >= 0) {
    // E_l = D_l^-1 B_l^T = (B_l D_l^-1)^T.
    Y.noalias() -= blk->Jl * factor.B_D_inv[blk->leg].transpose();
    blk->K.noalias() = blk->Jl * factor.D_inv[blk->leg];
  } else {
    blk->K.setZero();
  }
  // W = L^-1 Y^T by forward substitution (fixed size; Eigen's triangular solve dispatches to its
  // general blocked kernel here). L: factor.schur_L, lower triangle.
  // Built transposed in a local (its columns, W's rows, are contiguous) and stored once: writing
  // W's strided rows and reading them back stalled on store forwarding (3 % of the flat bench).
  const Mat6& L = factor.schur_L;
  Mat36 Wt;
  for (int r = 0; r < 6; ++r) {
    Vec3 row = Y.col(r);
    for (int k = 0; k < r; ++k) row -= L(r, k) * Wt.col(k);
    Wt.col(r) = row * factor.schur_inv_diag[r];
  }
  blk->W = Wt.transpose();
  blk->G.noalias() = Wt * Wt.transpose();
  if (blk->leg >= 0) blk->G.noalias() += blk->K * blk->Jl.transpose();
  if (blk->rows == 3) blk->G_inv = blk->G.inverse();
  blk->sliding = false;
  blk->c_free.noalias() = blk->Jb * v_free.head<6>();
  if (blk->leg >= 0) blk->c_free.noalias() += blk->Jl * v_free.segment<3>(6 + 3 * blk->leg);
}

// FinishBlock for a block of one row, a foot's secondary contact (GroupFootContacts): Jb and Jl
// hold its normal row in row 0 and zeros below. Computes what FinishBlock would for that row
// (W's first column, K's first row, G(0, 0), c_free.x()) and zeros for the rest, which nothing
// reads for a one-row block but products with it. A foot's secondaries on the rough throughput
// bench (2.7 a step against 3.9 primaries, nearly all of them speculative: a gap within the
// margin) paid for three rows and a 3 x 3 inverse each.
void FinishNormalRow(const ArrowFactor& factor, const VecV& v_free, ConstraintBlock* blk) {
  Eigen::Matrix<double, 1, 6> y = blk->Jb.row(0);
  blk->K.setZero();
  double c = blk->Jb.row(0).dot(v_free.head<6>());
  if (blk->leg >= 0) {
    y.noalias() -= blk->Jl.row(0) * factor.B_D_inv[blk->leg].transpose();
    blk->K.row(0).noalias() = blk->Jl.row(0) * factor.D_inv[blk->leg];
    c += blk->Jl.row(0).dot(v_free.segment<3>(6 + 3 * blk->leg));
  }
  // W's column by forward substitution with L = factor.schur_L (FinishBlock).
  const Mat6& L = factor.schur_L;
  Vec6 w;
  for (int r = 0; r < 6; ++r) {
    double v = y[r];
    for (int k = 0; k < r; ++k) v -= L(r, k) * w[k];
    w[r] = v * factor.schur_inv_diag[r];
  }
  blk->W.setZero();
  blk->W.col(0) = w;
  blk->G.setZero();
  blk->G(0, 0) = w.squaredNorm();
  if (blk->leg >= 0) blk->G(0, 0) += blk->K.row(0).dot(blk->Jl.row(0));
  blk->sliding = false;
  blk->c_free = Vec3(c, 0.0, 0.0);
}

// The sweeps' per-block helpers (BlockVelocity, SolveContact, NormalVelocity, Accumulate) are
// forced inline. Out of line, the Vec3s passed between them and the sweep (24 bytes: results
// and arguments go through memory) are written as scalars on one side and reloaded as 16-byte
// vectors on the other, loads the store buffer cannot forward: a stall per call (the
// instruction after one such reload drew 16 % of SolveConstraints' own samples on the flat
// bench; inlined, the flat probe runs 5 % faster).

// Constraint-space velocity of block i under the current impulses of all blocks.
[[gnu::always_inline]] inline Vec3 BlockVelocity(const ContactSolverWorkspace& ws,
                                                 const ConstraintBlock& blk) {
  Vec3 c = blk.c_free;
  c.noalias() += blk.W.transpose() * ws.w;
  if (blk.leg >= 0) c.noalias() += blk.K * ws.y[blk.leg];
  return c;
}

// Sliding on the cone edge lambda = lambda_n (1, -mu u), u = (cos theta, sin theta) the slip
// direction: lambda_n follows from the normal row (c_n = target),
//   g(u) = G_nn - mu G_nt . u,  lambda_n = (target - c0_n) / g,
// and the slip is s(u) = c0_t + lambda_n (G_tn - mu G_tt u). The solution has s parallel to u
// with s . u >= 0: a root of the misalignment f(theta) = u_perp . s, found by Newton's method
// with the analytic derivative
//   f' = -u . s + u_perp . s',  s' = lambda_n' (G_tn - mu G_tt u) - mu lambda_n G_tt u_perp,
//   lambda_n' = -lambda_n g' / g,  g' = -mu G_nt . u_perp.
struct SlideEval {
  double f = 0.0, df = 0.0, lambda_n = 0.0, along = 0.0;  // along = s . u
  bool valid = false;
};

// One contact's sliding problem, its terms taken out of G and c0 once per solve.
class SlideProblem {
 public:
  SlideProblem(const Mat3& G, const Vec3& c0, double target, double mu)
      : g_nn_(G(0, 0)),
        rhs_(target - c0.x()),
        mu_(mu),
        g_nt_(G(0, 1), G(0, 2)),
        g_tn_(G(1, 0), G(2, 0)),
        c_t_(c0.tail<2>()),
        G_tt_(G.bottomRightCorner<2, 2>()) {}

  SlideEval Evaluate(const Eigen::Vector2d& u) const {
    SlideEval out;
    const Eigen::Vector2d u_perp(-u.y(), u.x());
    const double g = g_nn_ - mu_ * g_nt_.dot(u);
    if (!(g > 0.0)) return out;
    const double inv_g = 1.0 / g;
    out.lambda_n = rhs_ * inv_g;
    const double dg = -mu_ * g_nt_.dot(u_perp);
    const double dlambda_n = -out.lambda_n * dg * inv_g;
    const Eigen::Vector2d push = g_tn_ - mu_ * (G_tt_ * u);
    const Eigen::Vector2d s = c_t_ + out.lambda_n * push;
    const Eigen::Vector2d ds = dlambda_n * push - (mu_ * out.lambda_n) * (G_tt_ * u_perp);
    out.along = u.dot(s);
    out.f = u_perp.dot(s);
    out.df = -out.along + u_perp.dot(ds);
    out.valid = out.lambda_n >= 0.0;
    return out;
  }

  // Newton's step -f / df for the misalignment at the unit slip direction u, clamped to
  // [-0.5, 0.5], and whether s . u >= 0 there; false where Evaluate(u) would not be valid or
  // df = 0. The same quantities as Evaluate's, with f and df both scaled by g^2 so that lambda_n
  // is never formed: one division instead of three on NewtonSlide's chain of dependent
  // operations (g s = g c_t + rhs push, g^2 s' = -rhs g' push - mu rhs g G_tt u_perp).
  bool NewtonStep(const Eigen::Vector2d& u, double* step, bool* along_ok) const {
    const double g = g_nn_ - mu_ * g_nt_.dot(u);
    if (!(g > 0.0) || !(rhs_ >= 0.0)) return false;  // lambda_n = rhs / g < 0: pulls
    const Eigen::Vector2d u_perp(-u.y(), u.x());
    const double dg = -mu_ * g_nt_.dot(u_perp);
    const Eigen::Vector2d push = g_tn_ - mu_ * (G_tt_ * u);
    const Eigen::Vector2d gs = g * c_t_ + rhs_ * push;
    const Eigen::Vector2d g2ds = (-rhs_ * dg) * push - (mu_ * rhs_ * g) * (G_tt_ * u_perp);
    const double along = u.dot(gs);
    const double f = g * u_perp.dot(gs);
    const double df = -g * along + u_perp.dot(g2ds);
    if (df == 0.0) return false;
    *step = std::clamp(-f / df, -0.5, 0.5);
    *along_ok = along >= 0.0;
    return true;
  }

  // The direction v / |v| (v = u + step u_perp, norm = |v|) into *u and the normal impulse there
  // (the normal row alone) into e->lambda_n, from v itself: the two divisions do not wait on each
  // other. False where Evaluate(v / |v|) would not be valid.
  bool TurnTo(const Eigen::Vector2d& v, double norm, Eigen::Vector2d* u, SlideEval* e) const {
    const double g_norm = g_nn_ * norm - mu_ * g_nt_.dot(v);  // g at v / |v|, times |v|
    *u = v / norm;
    if (!(g_norm > 0.0)) return false;
    e->lambda_n = rhs_ * norm / g_norm;
    return e->lambda_n >= 0.0;
  }

  // The slip of a frictionless push lambda_n = ln0.
  Eigen::Vector2d FrictionlessSlip(double ln0) const { return c_t_ + ln0 * g_tn_; }

 private:
  double g_nn_, rhs_, mu_;
  Eigen::Vector2d g_nt_, g_tn_, c_t_;
  Eigen::Matrix2d G_tt_;
};

Vec3 SlidingImpulse(double lambda_n, double mu, const Eigen::Vector2d& u) {
  return Vec3(lambda_n, -mu * lambda_n * u.x(), -mu * lambda_n * u.y());
}

Eigen::Vector2d UnitAt(double theta) { return {std::cos(theta), std::sin(theta)}; }

// SolveSliding's grids over the circle: kSlipGrid + 1 angles theta_k = -pi + 2 pi k / kSlipGrid
// (k = 0 .. kSlipGrid, both ends at -pi = pi), the coarse grid every kSlipGridStride-th of them
// (the same angles to the bit: the two grids' steps differ by a power of two). The unit vectors
// are computed once, so the grids cost no trigonometry. (With sincos per grid point and a
// 60-step bisection, this fallback took 5-7 % of a step under the rough bench's random targets:
// some 0.2 grid searches per step, a fifth of them on the fine grid.)
constexpr int kSlipGrid = 512;
constexpr int kSlipGridStride = 16;  // the coarse grid: 32 angles
double SlipGridAngle(int k) { return -std::numbers::pi + 2.0 * std::numbers::pi * k / kSlipGrid; }
const std::array<Eigen::Vector2d, kSlipGrid + 1>& SlipGrid() {
  static const std::array<Eigen::Vector2d, kSlipGrid + 1> grid = [] {
    std::array<Eigen::Vector2d, kSlipGrid + 1> g;
    for (int k = 0; k <= kSlipGrid; ++k) g[k] = UnitAt(SlipGridAngle(k));
    return g;
  }();
  return grid;
}

// Newton's method on the misalignment from the unit slip direction *u, turning it by atan(step)
// per iteration (no trigonometry). It stops after the first step below kSlideAcceptStep and does
// not evaluate again to confirm it: Newton converges quadratically, so *u is then within about
// C step^2 of the root, and the solver's sweeps refine it (each one starts Newton from the last
// sweep's direction). The converged impulses are as exact as with the root solved to rounding:
// the convergence test bounds the last sweep's change of the friction impulse, mu lambda_n
// times that sweep's step, below the tolerance. (Solving to |step| < 1e-10 instead took 2.7
// evaluations per call on the flat bench, this takes 1.1, with the same number of sweeps.)
// Each iteration is a chain of dependent operations (NewtonStep, the turn, TurnTo): with
// Evaluate's three divisions and a normalisation on it, this was 13 % of the flat bench's step;
// with one division, a square root and two independent divisions, fixed-work wall time -3 %
// flat, -1 % rough.
// On success e->lambda_n holds lambda_n at *u (its other fields are not set); false if it leaves
// the valid region, reaches the anti-parallel root (s . u < 0) or does not settle in 20
// iterations.
bool NewtonSlide(const SlideProblem& problem, Eigen::Vector2d* u, SlideEval* e) {
  constexpr double kSlideAcceptStep = 0.05;  // rad
  for (int it = 0; it < 20; ++it) {
    double step = 0.0;
    bool along_ok = false;
    if (!problem.NewtonStep(*u, &step, &along_ok)) return false;
    const bool last = std::abs(step) < kSlideAcceptStep;
    if (last && !along_ok) return false;
    const Eigen::Vector2d v = *u + step * Eigen::Vector2d(-u->y(), u->x());
    const double norm = std::sqrt(v.squaredNorm());
    if (last) return problem.TurnTo(v, norm, u, e);
    *u = v / norm;
  }
  return false;
}

// A sign change of the misalignment f (an invalid direction counting as f <= 0) in the slip
// angle bracket [lo, hi], where f(lo) = f_lo and f(hi) = f_hi are valid and of opposite signs
// (f > 0 at exactly one end): Illinois regula falsi, the best end returned once the bracket is
// narrower than kAngleTolerance (about 7 evaluations; bisection to rounding took 60). An invalid
// trial point (the cone edge would pull, g <= 0 or lambda_n < 0) switches it to bisection, which
// converges to the sign change as before.
double BracketedSlipRoot(const SlideProblem& problem, double lo, double f_lo, double hi,
                         double f_hi) {
  constexpr double kAngleTolerance = 1e-13;  // rad
  const bool lo_positive = f_lo > 0.0;
  bool secant = true;
  int side = 0;  // which end the last iteration moved: -1 lo, +1 hi
  for (int it = 0; it < 100 && hi - lo > kAngleTolerance; ++it) {
    const double w = hi - lo;
    double x = 0.5 * (lo + hi);
    if (secant) x = std::clamp(lo - f_lo * w / (f_hi - f_lo), lo + 1e-3 * w, hi - 1e-3 * w);
    const SlideEval ev = problem.Evaluate(UnitAt(x));
    if (!ev.valid) secant = false;
    const bool positive = ev.valid && ev.f > 0.0;
    if (ev.valid && ev.f == 0.0) return x;
    if (positive == lo_positive) {
      lo = x;
      f_lo = ev.f;
      if (side == -1) f_hi *= 0.5;
      side = -1;
    } else {
      hi = x;
      f_hi = ev.f;
      if (side == +1) f_lo *= 0.5;
      side = +1;
    }
  }
  if (!secant) return 0.5 * (lo + hi);
  return std::abs(f_lo) <= std::abs(f_hi) ? lo : hi;
}

// The sliding impulse *lambda of one contact (on its cone's edge, the friction against the
// slip) with Delassus block G given c0, its velocity without its own impulse, and ln0 =
// (target - c0_n) / G_nn, the push without friction. Newton from the last sweep's slip direction
// (was_sliding), then from the slip of a frictionless push and from its opposite; if none
// settles on a consistent root, a grid over the circle and a bracketed root (BracketedSlipRoot).
// Returns false, leaving the block's slip warm start as it was, if no consistent slip exists
// (degenerate G).
bool SolveSliding(const Mat3& G, const Vec3& c0, double ln0, bool was_sliding, ConstraintBlock* blk,
                  Vec3* lambda) {
  const double mu = blk->mu;
  const SlideProblem problem(G, c0, blk->target, mu);
  const auto accept = [&](const Eigen::Vector2d& u, const SlideEval& e) {
    blk->sliding = true;
    blk->slip_direction = u;
    *lambda = SlidingImpulse(e.lambda_n, mu, u);
    return true;
  };
  SlideEval e;
  if (was_sliding) {
    Eigen::Vector2d u = blk->slip_direction;
    if (NewtonSlide(problem, &u, &e)) return accept(u, e);
  }
  const Eigen::Vector2d s0 = problem.FrictionlessSlip(ln0);
  const double norm = s0.norm();
  const Eigen::Vector2d u0 = norm > 0.0 ? Eigen::Vector2d(s0 / norm) : Eigen::Vector2d::UnitX();
  for (const Eigen::Vector2d& start : {u0, Eigen::Vector2d(-u0)}) {
    Eigen::Vector2d u = start;
    if (NewtonSlide(problem, &u, &e)) return accept(u, e);
  }
  // A coarse grid first; a finer one if it brackets no consistent root (two roots close
  // together, e.g. a fast slide with strong normal-tangent coupling, give no sign change).
  const std::array<Eigen::Vector2d, kSlipGrid + 1>& grid = SlipGrid();
  for (const int stride : {kSlipGridStride, 1}) {
    SlideEval prev = problem.Evaluate(grid[0]);
    for (int k = stride; k <= kSlipGrid; k += stride) {
      const SlideEval cur = problem.Evaluate(grid[k]);
      if (cur.valid && prev.valid && (cur.f > 0.0) != (prev.f > 0.0)) {
        const Eigen::Vector2d root = UnitAt(
            BracketedSlipRoot(problem, SlipGridAngle(k - stride), prev.f, SlipGridAngle(k), cur.f));
        e = problem.Evaluate(root);
        if (e.valid && e.along >= 0.0) return accept(root, e);
      }
      prev = cur;
    }
  }
  return false;
}

// The exact impulse of one contact with Delassus block G (inverse G_inv) given c0, its velocity
// without its own impulse; updates the block's slip warm start. When no consistent slip exists
// (degenerate G) it pushes along the normal only and sets *degenerate, if given.
[[gnu::always_inline]] inline Vec3 SolveContact(const Mat3& G, const Mat3& G_inv, const Vec3& c0,
                                                ConstraintBlock* blk, bool* degenerate = nullptr) {
  const double target = blk->target, mu = blk->mu;
  const bool was_sliding = blk->sliding;
  blk->sliding = false;
  if (c0.x() >= target) return Vec3::Zero();  // separates (or closes no faster than allowed)
  // Sticking: c = (target, 0, 0). In scalars, and the cone test squared: through Eigen's Vec3
  // the compiler assembled the operands on the stack and reloaded them in wider pieces than it
  // stored (store-forwarding stalls), and the test waited on a square root.
  const double r0 = target - c0.x(), r1 = -c0.y(), r2 = -c0.z();
  const double s0 = G_inv(0, 0) * r0 + G_inv(0, 1) * r1 + G_inv(0, 2) * r2;
  const double s1 = G_inv(1, 0) * r0 + G_inv(1, 1) * r1 + G_inv(1, 2) * r2;
  const double s2 = G_inv(2, 0) * r0 + G_inv(2, 1) * r1 + G_inv(2, 2) * r2;
  if (s0 >= 0.0 && s1 * s1 + s2 * s2 <= (mu * s0) * (mu * s0)) return Vec3(s0, s1, s2);
  const double ln0 = (target - c0.x()) / G(0, 0);
  if (mu <= 0.0) return Vec3(std::max(0.0, ln0), 0.0, 0.0);
  Vec3 slide;
  if (SolveSliding(G, c0, ln0, was_sliding, blk, &slide)) return slide;
  // Degenerate (no consistent slip direction): push along the normal only.
  if (degenerate != nullptr) *degenerate = true;
  return Vec3(std::max(0.0, ln0), 0.0, 0.0);
}

using SecondaryVec = Eigen::Matrix<double, kMaxFootContacts - 1, 1>;
static_assert(kMaxFootContacts == 3, "SolveFootGroup's active-set algebra is written for 2 x 2");

// Normal velocity of a 1-row block under the current impulses of all blocks.
[[gnu::always_inline]] inline double NormalVelocity(const ContactSolverWorkspace& ws,
                                                    const ConstraintBlock& blk) {
  double c = blk.c_free.x() + blk.W.col(0).dot(ws.w);
  if (blk.leg >= 0) c += blk.K.row(0).dot(ws.y[blk.leg]);
  return c;
}

// The exact impulses of a foot's group (ConstraintBlock): primary p and its m secondaries, given
// the group's velocities without its own impulses (c0_p, c0_s). For each active set A of the
// secondaries (the last sweep's first, then the others in a fixed order) the secondaries in A
// take what keeps their normal velocity at its target, lambda_A = G_AA^-1 (t_A - c0_A - G_Ap
// lambda_p); substituted, the primary sees the Schur complement G_pp - G_pA G_AA^-1 G_Ap and
// solves its cone exactly on it. The answer is the first set whose impulses are >= 0, whose
// inactive secondaries do not approach faster than allowed, and whose cone solve is not
// degenerate. If there is none (rare, for a fast-sliding foot: the primary's friction turns with
// the set), Gauss-Seidel within the group from the current impulses *lambda_p, *lambda_s
// (in/out). Checked against J v_next by ContactTest.FootContactGroupsSatisfyTheContactConditions.
void SolveFootGroup(const ContactSolverWorkspace& ws, const Vec3& c0_p, const SecondaryVec& c0_s,
                    ConstraintBlock* p, Vec3* lambda_p, SecondaryVec* lambda_s) {
  constexpr double kEps = 1e-10;
  constexpr int kMaxGroupFallbackSweeps = 16;
  const int m = p->num_secondaries;
  SecondaryVec t_s = SecondaryVec::Zero();
  for (int a = 0; a < m; ++a) t_s[a] = ws.blocks[p->secondaries[a]].target;
  const unsigned num_sets = 1u << m;
  for (unsigned k = 0; k < num_sets; ++k) {
    // The last sweep's set first, then the rest in order.
    const unsigned set = k == 0 ? p->active_secondaries : (k <= p->active_secondaries ? k - 1 : k);
    Vec3 lp;
    SecondaryVec ls = SecondaryVec::Zero();
    bool degenerate = false;
    if (set == 0) {
      lp = SolveContact(p->G, p->G_inv, c0_p, p, &degenerate);
    } else {
      // Active indices and the reduced matrices (at most 2 x 2).
      int idx[kMaxFootContacts - 1];
      int n = 0;
      for (int a = 0; a < m; ++a) {
        if (set & (1u << a)) idx[n++] = a;
      }
      Eigen::Matrix2d G_AA = Eigen::Matrix2d::Identity();
      Eigen::Matrix<double, 3, 2> G_pA = Eigen::Matrix<double, 3, 2>::Zero();
      Eigen::Vector2d r_A = Eigen::Vector2d::Zero();  // t_A - c0_A
      for (int u = 0; u < n; ++u) {
        G_pA.col(u) = p->G_ps.col(idx[u]);
        r_A[u] = t_s[idx[u]] - c0_s[idx[u]];
        for (int v = 0; v < n; ++v) G_AA(u, v) = p->G_ss(idx[u], idx[v]);
      }
      Eigen::Matrix2d G_AA_inv = Eigen::Matrix2d::Identity();
      if (n == 1) {
        if (!(G_AA(0, 0) > 0.0)) continue;
        G_AA_inv(0, 0) = 1.0 / G_AA(0, 0);
      } else {
        const double det = G_AA.determinant();
        if (!(det > 1e-12 * G_AA(0, 0) * G_AA(1, 1))) continue;
        G_AA_inv = G_AA.inverse();
      }
      const Eigen::Matrix<double, 3, 2> F = G_pA * G_AA_inv;  // G_pA G_AA^-1
      const Mat3 G_eff = p->G - F * G_pA.transpose();
      const Vec3 c0_eff = c0_p + F * r_A;
      lp = SolveContact(G_eff, G_eff.inverse(), c0_eff, p, &degenerate);
      const Eigen::Vector2d l_A = G_AA_inv * (r_A - G_pA.transpose() * lp);
      for (int u = 0; u < n; ++u) ls[idx[u]] = l_A[u];
    }
    bool consistent = !degenerate;
    for (int a = 0; a < m && consistent; ++a) {
      if (set & (1u << a)) {
        consistent = ls[a] >= -kEps;
      } else {
        const double c = c0_s[a] + p->G_ps.col(a).dot(lp) + p->G_ss.row(a).dot(ls);
        consistent = c >= t_s[a] - kEps;
      }
    }
    if (!consistent) continue;
    for (int a = 0; a < m; ++a) ls[a] = std::max(0.0, ls[a]);
    p->active_secondaries = set;
    *lambda_p = lp;
    *lambda_s = ls;
    return;
  }
  // No active set is consistent (the primary's friction turns with the set): Gauss-Seidel
  // within the group from the current impulses, primary then secondaries, as the sweeps would.
  Vec3 lp = *lambda_p;
  SecondaryVec ls = *lambda_s;
  for (int it = 0; it < kMaxGroupFallbackSweeps; ++it) {
    const Vec3 next_p = SolveContact(p->G, p->G_inv, c0_p + p->G_ps * ls, p);
    double change = (next_p - lp).cwiseAbs().maxCoeff();
    lp = next_p;
    for (int a = 0; a < m; ++a) {
      const double c =
          c0_s[a] + p->G_ps.col(a).dot(lp) + p->G_ss.row(a).dot(ls) - p->G_ss(a, a) * ls[a];
      const double next = std::max(0.0, (t_s[a] - c) / p->G_ss(a, a));
      change = std::max(change, std::abs(next - ls[a]));
      ls[a] = next;
    }
    if (change <= kEps) break;
  }
  p->active_secondaries = 0;
  for (int a = 0; a < m; ++a) {
    if (ls[a] > 0.0) p->active_secondaries |= 1u << a;
  }
  *lambda_p = lp;
  *lambda_s = ls;
}

using GroupVec = Eigen::Matrix<double, kMaxLegGroupRows, 1>;
// Modes of a leg group's cones (one base-3 digit each) and its secondaries (one bit each, above
// the digits): mode = sum_c cone_mode_c 3^c + secondaries * 3^cones.
enum ConeMode { kOff = 0, kStick = 1, kSlide = 2 };

int PowerOf3(int k) {
  int p = 1;
  for (int i = 0; i < k; ++i) p *= 3;
  return p;
}

// The cones of a leg group, the foot's primary first.
std::array<ConstraintBlock*, kMaxLegGroupCones> GroupCones(ContactSolverWorkspace* ws,
                                                           int primary) {
  std::array<ConstraintBlock*, kMaxLegGroupCones> cone{};
  ConstraintBlock& p = ws->blocks[primary];
  cone[0] = &p;
  for (int c = 1; c <= p.num_group_bodies; ++c) cone[c] = &ws->blocks[p.group_bodies[c - 1]];
  return cone;
}

// A mode of a leg group: its cones' modes, its active secondaries, the rows it holds at their
// targets (a sticking cone's three, its normal only if frictionless; an active secondary's
// normal) and its sliding cones.
struct GroupMode {
  std::array<ConeMode, kMaxLegGroupCones> cone{};
  unsigned secondaries = 0;
  std::array<int, kMaxLegGroupRows> linear{};
  int num_linear = 0;
  std::array<int, kMaxLegGroupCones> slides{};
  int num_slides = 0;
};

using GroupRows = Eigen::Block<const Eigen::Matrix<double, kMaxLegGroupRows, kMaxLegGroupRows>>;

using GroupLu = SmallLu<kMaxLegGroupRows>;

// c = c0 + G l over G's rows (G square).
void AddGroupVelocities(const GroupRows& G, const GroupVec& c0, const GroupVec& l, GroupVec* c) {
  *c = c0;
  const int n = static_cast<int>(G.rows());
  for (int r = 0; r < n; ++r) {
    double sum = 0.0;
    for (int k = 0; k < n; ++k) sum += G(r, k) * l[k];
    (*c)[r] += sum;
  }
}

// The sliding cones' misalignment for mode md with slip directions u: f_j the signed angle from
// u_j to the slip s_j (c[3 s + 1 .. 3 s + 2]), zero only when the slip is along u_j, so that the
// friction -mu lambda_n u_j opposes it.
Eigen::Vector3d Misalignment(const GroupMode& md,
                             const std::array<Eigen::Vector2d, kMaxLegGroupCones>& u,
                             const GroupVec& c) {
  Eigen::Vector3d f = Eigen::Vector3d::Zero();
  for (int j = 0; j < md.num_slides; ++j) {
    const Eigen::Vector2d slip = c.segment<2>(3 * md.slides[j] + 1);
    f[j] = std::atan2(u[j].x() * slip.y() - u[j].y() * slip.x(), u[j].dot(slip));
  }
  return f;
}

// ModeImpulses' linear solve A z = b, kept for the Jacobian (MisalignmentJacobian): the
// equation (row of G) of each unknown, the sliding cones' impulse directions d_j, A's factors and
// z (the linear rows' impulses, then the sliding cones' normal impulses).
struct ModeSolution {
  std::array<int, kMaxLegGroupRows> row;
  std::array<Vec3, kMaxLegGroupCones> d;
  GroupLu lu;
  std::array<double, kMaxLegGroupRows> z;
};

// G's row r against the impulse direction e of cone s.
double GroupRowAlong(const GroupRows& G, int r, int s, const Vec3& e) {
  return G(r, 3 * s) * e.x() + G(r, 3 * s + 1) * e.y() + G(r, 3 * s + 2) * e.z();
}

// The impulses *l of mode md when its sliding cone slides[j] slides along u[j] (friction
// -mu lambda_n u[j], or none if frictionless is set): the linear rows and the sliding cones'
// normal rows at their targets, one linear solve. A tiny Tikhonov shift keeps the solve finite
// where two sticking cones on one rigid body make it singular; the caller checks the rows.
// Also returns the velocities *c = c0 + G l, and the solve in *solution if given. False if the
// solve fails.
bool ModeImpulses(const GroupRows& G, const GroupVec& c0, const GroupVec& target,
                  const std::array<double, kMaxLegGroupCones>& mu, const GroupMode& md,
                  const std::array<Eigen::Vector2d, kMaxLegGroupCones>& u, bool frictionless,
                  GroupVec* l, GroupVec* c, ModeSolution* solution = nullptr) {
  ModeSolution local;
  ModeSolution& sol = solution != nullptr ? *solution : local;
  const int nl = md.num_linear, ns = md.num_slides, n = nl + ns;
  for (int v = 0; v < nl; ++v) sol.row[v] = md.linear[v];
  for (int j = 0; j < ns; ++j) {
    const int s = md.slides[j];
    sol.row[nl + j] = 3 * s;
    const double m = frictionless ? 0.0 : mu[s];
    sol.d[j] = Vec3(1.0, -m * u[j].x(), -m * u[j].y());
  }
  GroupLu& lu = sol.lu;
  lu.n = n;
  double scale = 0.0;
  for (int r = 0; r < n; ++r) {
    const int gr = sol.row[r];
    sol.z[r] = target[gr] - c0[gr];
    for (int v = 0; v < nl; ++v) lu.A[r][v] = G(gr, sol.row[v]);
    for (int j = 0; j < ns; ++j) lu.A[r][nl + j] = GroupRowAlong(G, gr, md.slides[j], sol.d[j]);
    scale = std::max(scale, std::abs(lu.A[r][r]));
  }
  for (int r = 0; r < n; ++r) lu.A[r][r] += 1e-12 * scale;
  if (!lu.Factor() || !lu.Solve(&sol.z)) return false;
  l->setZero();
  for (int v = 0; v < nl; ++v) (*l)[sol.row[v]] = sol.z[v];
  for (int j = 0; j < ns; ++j) l->segment<3>(3 * md.slides[j]) = sol.z[nl + j] * sol.d[j];
  AddGroupVelocities(G, c0, *l, c);
  return true;
}

// The Jacobian *J of the misalignment f = Misalignment(md, u, c) with respect to the slip angles
// theta_j (u_j = (cos, sin) theta_j), at the ModeImpulses solution `sol` (with friction) whose
// velocities are c; rows and columns past num_slides: the identity. With d_j' = dd_j/dtheta_j =
// (0, mu u_j,y, -mu u_j,x), only A's column of z_j changes, so dz/dtheta_j = -A^-1 a_j' z_j
// (a_j' = G's rows against d_j' at cone s_j), one more solve with the same factors; dl/dtheta_j
// scatters dz, plus z_j d_j' at cone s_j, and the slips change by ds = G dl (their rows only).
// For f_i = atan2(u_i x s_i, u_i . s_i):
//   df_i/dtheta_j = (dot (u_i x ds_i) - cross (u_i . ds_i)) / (cross^2 + dot^2) - delta_ij.
// False if the solve fails. (Forward differences cost one more ModeImpulses per sliding cone.)
bool MisalignmentJacobian(const GroupRows& G, const std::array<double, kMaxLegGroupCones>& mu,
                          const GroupMode& md,
                          const std::array<Eigen::Vector2d, kMaxLegGroupCones>& u,
                          const GroupVec& c, const ModeSolution& sol, Eigen::Matrix3d* J) {
  const int nl = md.num_linear, ns = md.num_slides, n = nl + ns;
  J->setIdentity();
  for (int j = 0; j < ns; ++j) {
    const int s = md.slides[j];
    const Vec3 d_prime(0.0, mu[s] * u[j].y(), -mu[s] * u[j].x());
    std::array<double, kMaxLegGroupRows> dz;
    for (int r = 0; r < n; ++r) dz[r] = -GroupRowAlong(G, sol.row[r], s, d_prime) * sol.z[nl + j];
    if (!sol.lu.Solve(&dz)) return false;
    for (int i = 0; i < ns; ++i) {
      const int si = md.slides[i];
      // ds_i = G's slip rows of cone si times dl (nonzero on the linear rows and the cones).
      Eigen::Vector2d ds = Eigen::Vector2d::Zero();
      for (int t = 0; t < 2; ++t) {
        const int gr = 3 * si + 1 + t;
        double sum = 0.0;
        for (int v = 0; v < nl; ++v) sum += G(gr, sol.row[v]) * dz[v];
        for (int k = 0; k < ns; ++k)
          sum += GroupRowAlong(G, gr, md.slides[k], sol.d[k]) * dz[nl + k];
        sum += GroupRowAlong(G, gr, s, d_prime) * sol.z[nl + j];
        ds[t] = sum;
      }
      const Eigen::Vector2d slip = c.segment<2>(3 * si + 1);
      const double cross = u[i].x() * slip.y() - u[i].y() * slip.x(), dot = u[i].dot(slip);
      const double dcross = u[i].x() * ds.y() - u[i].y() * ds.x(), ddot = u[i].dot(ds);
      (*J)(i, j) =
          (dot * dcross - cross * ddot) / (cross * cross + dot * dot) - (i == j ? 1.0 : 0.0);
    }
  }
  return true;
}

Eigen::Vector2d Rotated(const Eigen::Vector2d& u, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return {c * u.x() - s * u.y(), s * u.x() + c * u.y()};
}

// Newton's method on the slip angles of mode md's sliding cones (Misalignment = 0, its analytic
// Jacobian from ModeImpulses, a backtracking line search on |f|^2, steps of at most 0.5 rad)
// from *u. True if it settles with every sliding cone pushing; false as soon as the line search
// finds no decrease (stalled at a spurious minimum: the callers restart elsewhere). Taking the
// last trial step anyway, as before, ran such starts to the 20-iteration limit: 40 % of the leg
// groups' time on the rough bench, for starts that then failed; now some of them end in a
// restart that finds the mode (the rough bench's leg-group solves that find no consistent mode
// fell from 1.3 % to under 0.1 %). (With a forward-difference Jacobian, one more ModeImpulses
// per sliding cone and iteration, this and its solves were 6 % of a rough-bench step.)
bool NewtonGroupSlides(const GroupRows& G, const GroupVec& c0, const GroupVec& target,
                       const std::array<double, kMaxLegGroupCones>& mu, const GroupMode& md,
                       std::array<Eigen::Vector2d, kMaxLegGroupCones>* u, GroupVec* l,
                       GroupVec* c) {
  constexpr double kAngleTolerance = 1e-10;  // rad
  const int ns = md.num_slides;
  // The solves of the current point and of the line search's trial, swapped on acceptance.
  std::array<ModeSolution, 2> solutions;
  int current = 0;
  if (!ModeImpulses(G, c0, target, mu, md, *u, false, l, c, &solutions[current])) return false;
  Eigen::Vector3d f = Misalignment(md, *u, *c);
  for (int it = 0; it < 20; ++it) {
    if (f.cwiseAbs().maxCoeff() <= kAngleTolerance) {
      for (int j = 0; j < ns; ++j) {
        if ((*l)[3 * md.slides[j]] < 0.0) return false;
      }
      return true;
    }
    Eigen::Matrix3d J;
    if (!MisalignmentJacobian(G, mu, md, *u, *c, solutions[current], &J)) return false;
    // Rows and columns past ns: identity and zeros, so their step is 0.
    Eigen::Vector3d step = -J.partialPivLu().solve(f);
    const double largest = step.cwiseAbs().maxCoeff();
    if (!std::isfinite(largest)) return false;
    if (largest > 0.5) step *= 0.5 / largest;
    double a = 1.0;
    std::array<Eigen::Vector2d, kMaxLegGroupCones> u_next = *u;
    GroupVec l_next, c_next;
    Eigen::Vector3d f_next;
    bool decreased = false;
    for (int ls = 0; ls < 8 && !decreased; ++ls, a *= 0.5) {
      for (int j = 0; j < ns; ++j) u_next[j] = Rotated((*u)[j], a * step[j]);
      if (!ModeImpulses(G, c0, target, mu, md, u_next, false, &l_next, &c_next,
                        &solutions[1 - current])) {
        return false;
      }
      f_next = Misalignment(md, u_next, c_next);
      decreased = f_next.squaredNorm() < (1.0 - 1e-4 * a) * f.squaredNorm();
    }
    if (!decreased) return false;  // stalled (a spurious minimum of |f|^2): a restart's job
    current = 1 - current;
    *u = u_next;
    *l = l_next;
    *c = c_next;
    f = f_next;
  }
  return false;
}

// The unit vector at grid point `code` of a grid of per_cone angles per sliding cone, cone j.
Eigen::Vector2d GridDirection(int code, int per_cone, int j) {
  for (int i = 0; i < j; ++i) code /= per_cone;
  return Rotated(Eigen::Vector2d::UnitX(), 2.0 * std::numbers::pi * (code % per_cone) / per_cone);
}

// Mode md with two or more sliding cones: Newton (above) from the last sweep's slip directions,
// or from the slips of frictionless pushes; if that fails and restarts is set, against the
// friction of the current impulses `current`, then from the best few points of a coarse grid over
// the slip angles (the
// misalignment has spurious minima: on the 27 rough-ground and stair groups where the first start
// failed, one restart found every solution).
bool SolveGroupSlides(const GroupRows& G, const GroupVec& c0, const GroupVec& target,
                      const std::array<double, kMaxLegGroupCones>& mu, const GroupMode& md,
                      const std::array<ConstraintBlock*, kMaxLegGroupCones>& cone,
                      const std::array<bool, kMaxLegGroupCones>& was_sliding,
                      const GroupVec& current, bool restarts,
                      std::array<Eigen::Vector2d, kMaxLegGroupCones>* u, GroupVec* l, GroupVec* c) {
  constexpr int kRestarts = 4;
  const int ns = md.num_slides;
  if (!ModeImpulses(G, c0, target, mu, md, *u, true, l, c)) return false;
  for (int j = 0; j < ns; ++j) {
    const int s = md.slides[j];
    const Eigen::Vector2d slip = c->segment<2>(3 * s + 1);
    (*u)[j] = was_sliding[s] ? cone[s]->slip_direction
                             : (slip.norm() > 0.0 ? Eigen::Vector2d(slip.normalized())
                                                  : Eigen::Vector2d::UnitX());
  }
  if (NewtonGroupSlides(G, c0, target, mu, md, u, l, c)) return true;
  if (!restarts) return false;
  // Against the friction of the current impulses (near a solution after a few sweeps).
  bool has_friction = true;
  for (int j = 0; j < ns; ++j) {
    const Eigen::Vector2d friction = current.segment<2>(3 * md.slides[j] + 1);
    has_friction = has_friction && friction.norm() > 0.0;
    if (has_friction) (*u)[j] = -friction.normalized();
  }
  if (has_friction && NewtonGroupSlides(G, c0, target, mu, md, u, l, c)) return true;
  // The grid: 8 angles per cone for two sliding cones, 4 for three; the kRestarts points with
  // the smallest |f|^2 whose sliding cones all push.
  const int per_cone = ns == 2 ? 8 : 4;
  int points = 1;
  for (int j = 0; j < ns; ++j) points *= per_cone;
  std::array<double, kRestarts> best_merit;
  std::array<int, kRestarts> best_point;
  best_merit.fill(std::numeric_limits<double>::infinity());
  best_point.fill(-1);
  for (int g = 0; g < points; ++g) {
    std::array<Eigen::Vector2d, kMaxLegGroupCones> u_g;
    u_g.fill(Eigen::Vector2d::UnitX());
    for (int j = 0; j < ns; ++j) u_g[j] = GridDirection(g, per_cone, j);
    GroupVec l_g, c_g;
    if (!ModeImpulses(G, c0, target, mu, md, u_g, false, &l_g, &c_g)) continue;
    bool pushes = true;
    for (int j = 0; j < ns; ++j) pushes = pushes && l_g[3 * md.slides[j]] >= 0.0;
    if (!pushes) continue;
    double merit = Misalignment(md, u_g, c_g).squaredNorm();
    int point = g;
    for (int r = 0; r < kRestarts; ++r) {  // insertion into the sorted list
      if (merit < best_merit[r]) {
        std::swap(merit, best_merit[r]);
        std::swap(point, best_point[r]);
      }
    }
  }
  for (int r = 0; r < kRestarts && best_point[r] >= 0; ++r) {
    for (int j = 0; j < ns; ++j) (*u)[j] = GridDirection(best_point[r], per_cone, j);
    if (NewtonGroupSlides(G, c0, target, mu, md, u, l, c)) return true;
  }
  return false;
}

// The exact impulses *lambda (rows as in LegGroup) of a leg group given c0, the velocities of
// its rows without the group's own impulses. Each mode (the last sweep's first, then the others
// in a fixed order) holds its linear rows at their targets (GroupMode). With one sliding cone s
// the linear rows L are eliminated,
//   lambda_L = A^-1 (t_L - c0_L - G_Ls lambda_s),  A = G_LL,
// and s solves its cone edge exactly on the Schur complement G_ss - G_sL A^-1 G_Ls
// (SolveSliding); with more, Newton on their slip angles (SolveGroupSlides). A is only positive
// semi-definite when two sticking cones lie on one rigid body (a foot and its shank), so it is
// factored with a tiny Tikhonov shift and every held row of the answer is checked against its
// target: a mode whose rows cannot all hold (the rigid body cannot meet both targets) is
// rejected. The answer is the first mode whose sticking impulses lie in their cones, whose
// sliding impulses push, whose off cones and inactive secondaries do not approach faster than
// allowed, and whose rows hold. If there is none, one contact-by-contact pass from the current
// impulses (in/out), and the group gives up its exact solve for the rest of the step. With
// last_mode_only (a group formed early, kLegGroupEarlySweeps) only the last sweep's mode is
// tried, and if it is not consistent the contact-by-contact pass sets the mode the next sweep
// tries, the exact solve kept. Checked against J v_next by
// ContactTest.FootContactGroupsSatisfyTheContactConditions and
// ContactTest.FootUnderACyclingShankContactStaysSupported.
void SolveLegGroup(const GroupVec& c0, int primary, bool last_mode_only, ContactSolverWorkspace* ws,
                   LegGroup* group, GroupVec* lambda) {
  constexpr double kEps = 1e-10;          // N s, and m/s for the approach checks
  constexpr double kRowTolerance = 1e-8;  // m/s a held row may miss its target by
  ConstraintBlock& p = ws->blocks[primary];
  const std::array<ConstraintBlock*, kMaxLegGroupCones> cone = GroupCones(ws, primary);
  const int k = group->cones, m = p.num_secondaries, n = group->rows;
  const auto& G_full = group->G;
  const GroupRows G = G_full.topLeftCorner(n, n);
  GroupVec target = GroupVec::Zero();
  std::array<bool, kMaxLegGroupCones> was_sliding{};
  std::array<double, kMaxLegGroupCones> mu{};
  for (int c = 0; c < k; ++c) {
    target[3 * c] = cone[c]->target;
    was_sliding[c] = cone[c]->sliding;
    mu[c] = cone[c]->mu;
  }
  for (int a = 0; a < m; ++a) target[3 * k + a] = ws->blocks[p.secondaries[a]].target;
  const unsigned cone_codes = PowerOf3(k);
  const unsigned num_modes = !group->exact ? 0 : (last_mode_only ? 1 : cone_codes << m);
  // Two passes: every mode with one start for its slides, then the modes with two or more
  // sliding cones again with restarts (SolveGroupSlides), the costly part, only if needed.
  for (unsigned i = 0; i < (last_mode_only ? num_modes : 2 * num_modes); ++i) {
    const bool restarts = i >= num_modes;
    const unsigned order = i % num_modes;
    const unsigned mode = order == 0 ? group->mode : (order <= group->mode ? order - 1 : order);
    GroupMode md;
    bool frictionless_slide = false;
    for (int c = 0, code = mode % cone_codes; c < k; ++c, code /= 3) {
      md.cone[c] = static_cast<ConeMode>(code % 3);
      if (md.cone[c] == kSlide) {
        md.slides[md.num_slides++] = c;
        frictionless_slide = frictionless_slide || !(mu[c] > 0.0);
      } else if (md.cone[c] == kStick) {
        md.linear[md.num_linear++] = 3 * c;
        if (mu[c] > 0.0) {
          md.linear[md.num_linear++] = 3 * c + 1;
          md.linear[md.num_linear++] = 3 * c + 2;
        }
      }
    }
    md.secondaries = mode / cone_codes;
    for (int a = 0; a < m; ++a) {
      if (md.secondaries & (1u << a)) md.linear[md.num_linear++] = 3 * k + a;
    }
    if (frictionless_slide) continue;  // a frictionless cone's push is its stick mode
    if (restarts && md.num_slides < 2) continue;
    GroupVec l = GroupVec::Zero(), c = c0;
    std::array<Eigen::Vector2d, kMaxLegGroupCones> u;
    u.fill(Eigen::Vector2d::UnitX());
    const int nl = md.num_linear;
    if (md.num_slides >= 2) {
      if (!SolveGroupSlides(G, c0, target, mu, md, cone, was_sliding, *lambda, restarts, &u, &l,
                            &c))
        continue;
    } else if (md.num_slides == 1) {
      const int s = md.slides[0];
      // The linear rows eliminated: x0 = A^-1 r and X = A^-1 G_Ls (A = G_LL, r = t_L - c0_L).
      SmallCholesky<kMaxLegGroupRows> A;
      A.n = nl;
      std::array<double, kMaxLegGroupRows> x0;
      std::array<std::array<double, kMaxLegGroupRows>, 3> X;  // columns
      double scale = 0.0;
      for (int a = 0; a < nl; ++a) {
        const int ga = md.linear[a];
        x0[a] = target[ga] - c0[ga];
        for (int b = 0; b <= a; ++b) A.A[a][b] = G(ga, md.linear[b]);
        for (int t = 0; t < 3; ++t) X[t][a] = G(ga, 3 * s + t);
        scale = std::max(scale, A.A[a][a]);
      }
      Mat3 G_eff = G.block<3, 3>(3 * s, 3 * s);
      Vec3 c0_eff = c0.segment<3>(3 * s);
      if (nl > 0) {
        for (int a = 0; a < nl; ++a) A.A[a][a] += 1e-12 * scale;
        if (!A.Factor()) continue;
        A.Solve(&x0);
        for (int t = 0; t < 3; ++t) A.Solve(&X[t]);
        // G_eff -= G_sL A^-1 G_Ls and c0_eff += G_sL A^-1 r, with G_sL = G_Ls^T.
        for (int t = 0; t < 3; ++t) {
          for (int a = 0; a < nl; ++a) {
            const double g = G(md.linear[a], 3 * s + t);  // (G_Ls)_at = (G_sL)_ta
            c0_eff[t] += g * x0[a];
            for (int t2 = 0; t2 < 3; ++t2) G_eff(t, t2) -= g * X[t2][a];
          }
        }
      }
      if (c0_eff.x() >= target[3 * s] || !(G_eff(0, 0) > 0.0)) continue;
      const double ln0 = (target[3 * s] - c0_eff.x()) / G_eff(0, 0);
      Vec3 x_s;
      if (!SolveSliding(G_eff, c0_eff, ln0, was_sliding[s], cone[s], &x_s)) continue;
      u[0] = cone[s]->slip_direction;
      for (int a = 0; a < nl; ++a) {
        l[md.linear[a]] = x0[a] - (X[0][a] * x_s.x() + X[1][a] * x_s.y() + X[2][a] * x_s.z());
      }
      l.segment<3>(3 * s) = x_s;
      c.head(n).noalias() += G * l.head(n);
    } else if (nl > 0) {
      if (!ModeImpulses(G, c0, target, mu, md, u, false, &l, &c)) continue;
    }
    // The checks.
    bool consistent = true;
    for (int a = 0; a < nl && consistent; ++a) {
      consistent = std::abs(c[md.linear[a]] - target[md.linear[a]]) <= kRowTolerance;
    }
    for (int j = 0; j < md.num_slides && consistent; ++j) {
      const int row = 3 * md.slides[j];
      consistent = std::abs(c[row] - target[row]) <= kRowTolerance && l[row] >= -kEps;
    }
    for (int cc = 0; cc < k && consistent; ++cc) {
      const Vec3 lc = l.segment<3>(3 * cc);
      if (md.cone[cc] == kStick) {
        consistent = lc.x() >= -kEps && lc.tail<2>().norm() <= mu[cc] * lc.x() + kEps;
      } else if (md.cone[cc] == kOff) {
        consistent = c[3 * cc] >= target[3 * cc] - kEps;
      }
    }
    for (int a = 0; a < m && consistent; ++a) {
      const int row = 3 * k + a;
      consistent = (md.secondaries & (1u << a)) ? l[row] >= -kEps : c[row] >= target[row] - kEps;
    }
    if (!consistent) continue;
    // Project the last rounding into the cones.
    for (int cc = 0; cc < k; ++cc) {
      if (md.cone[cc] == kOff) continue;
      const double ln = std::max(0.0, l[3 * cc]);
      const double lt = l.segment<2>(3 * cc + 1).norm();
      const double limit = mu[cc] * ln;
      l[3 * cc] = ln;
      if (lt > limit) l.segment<2>(3 * cc + 1) *= lt > 0.0 ? limit / lt : 0.0;
    }
    for (int a = 0; a < m; ++a) l[3 * k + a] = std::max(0.0, l[3 * k + a]);
    for (int cc = 0; cc < k; ++cc) cone[cc]->sliding = md.cone[cc] == kSlide;
    for (int j = 0; j < md.num_slides; ++j) cone[md.slides[j]]->slip_direction = u[j];
    p.active_secondaries = md.secondaries;
    group->mode = mode;
    *lambda = l;
    return;
  }
  // No mode is consistent: one pass contact by contact from the current impulses, as the sweeps
  // would without the group (the foot with its secondaries, then the body contacts), so that
  // the sweeps' residual still tells whether they converge.
  if (!last_mode_only) group->exact = false;
  GroupVec l = *lambda;
  {
    const GroupVec cv = c0 + G_full * l;
    Vec3 lp = l.head<3>();
    SecondaryVec ls = SecondaryVec::Zero(), c0_s = SecondaryVec::Zero();
    for (int a = 0; a < m; ++a) ls[a] = l[3 * k + a];
    Vec3 c0_p = cv.head<3>() - p.G * lp;
    for (int a = 0; a < m; ++a) {
      c0_p -= G.block<3, 1>(0, 3 * k + a) * ls[a];
      c0_s[a] = cv[3 * k + a] - G.block<1, 3>(3 * k + a, 0).dot(lp);
      for (int b = 0; b < m; ++b) c0_s[a] -= G(3 * k + a, 3 * k + b) * ls[b];
    }
    if (m > 0) {
      SolveFootGroup(*ws, c0_p, c0_s, &p, &lp, &ls);
    } else {
      lp = SolveContact(p.G, p.G_inv, c0_p, &p);
    }
    l.head<3>() = lp;
    for (int a = 0; a < m; ++a) l[3 * k + a] = ls[a];
  }
  for (int cc = 1; cc < k; ++cc) {
    ConstraintBlock* b = cone[cc];
    const Vec3 own = l.segment<3>(3 * cc);
    const Vec3 cv = c0.segment<3>(3 * cc) + G.middleRows<3>(3 * cc) * l.head(n) - b->G * own;
    l.segment<3>(3 * cc) = SolveContact(b->G, b->G_inv, cv, b);
  }
  unsigned mode = 0, digit = 1;
  for (int cc = 0; cc < k; ++cc, digit *= 3) {
    if (l[3 * cc] > 0.0) mode += digit * (cone[cc]->sliding ? kSlide : kStick);
  }
  group->mode = mode + cone_codes * p.active_secondaries;
  *lambda = l;
}

// Applies the change delta of block blk's impulse to the accumulated velocities.
[[gnu::always_inline]] inline void Accumulate(const ConstraintBlock& blk, const Vec3& delta,
                                              ContactSolverWorkspace* ws) {
  ws->w.noalias() += blk.W * delta;
  if (blk.leg >= 0) ws->y[blk.leg].noalias() += blk.Jl.transpose() * delta;
}

// Accumulate for a change d of a one-row block's impulse (a secondary's normal; nothing when it
// is 0, as for an inactive secondary in most sweeps).
[[gnu::always_inline]] inline void AccumulateNormal(const ConstraintBlock& blk, double d,
                                                    ContactSolverWorkspace* ws) {
  if (d == 0.0) return;
  ws->w.noalias() += blk.W.col(0) * d;
  if (blk.leg >= 0) ws->y[blk.leg].noalias() += blk.Jl.row(0).transpose() * d;
}

// Turns the contact blocks of each foot after its first (the nearest point, CollideFeet adds
// them nearest first) into that primary's secondaries: normal row only, and the Delassus terms
// between the group's rows. BuildConstraints applies the same rule (a foot's second and third
// contacts) when it builds the secondaries as one-row blocks (FinishNormalRow): the two must agree.
void GroupFootContacts(Data* data) {
  ContactSolverWorkspace& ws = data->solver;
  std::array<int, kNumLegs> primary;
  primary.fill(-1);
  for (int i = 0; i < ws.num_blocks; ++i) {
    ConstraintBlock& blk = ws.blocks[i];
    blk.primary = -1;
    blk.num_secondaries = 0;
    const int leg = data->contacts.contacts[blk.contact].leg;
    if (leg < 0) continue;
    if (primary[leg] < 0) {
      primary[leg] = i;
      blk.G_ps.setZero();
      blk.G_ss.setIdentity();
      continue;
    }
    ConstraintBlock& p = ws.blocks[primary[leg]];
    if (p.num_secondaries == kMaxFootContacts - 1) continue;  // cannot happen with CollideFeet
    const int a = p.num_secondaries++;
    p.secondaries[a] = i;
    blk.primary = primary[leg];
    blk.rows = 1;
    blk.mu = 0.0;
    blk.lambda = Vec3(std::max(0.0, blk.lambda.x()), 0.0, 0.0);
    // G_ij = W_i^T W_j + K_i Jl_j^T (one leg).
    p.G_ps.col(a).noalias() = p.W.transpose() * blk.W.col(0);
    p.G_ps.col(a).noalias() += p.K * blk.Jl.row(0).transpose();
    for (int b = 0; b <= a; ++b) {
      const ConstraintBlock& other = ws.blocks[p.secondaries[b]];
      const double g = blk.W.col(0).dot(other.W.col(0)) + blk.K.row(0).dot(other.Jl.row(0));
      p.G_ss(a, b) = g;
      p.G_ss(b, a) = g;
    }
  }
  for (int l = 0; l < kNumLegs; ++l) {
    if (primary[l] < 0) continue;
    ConstraintBlock& p = ws.blocks[primary[l]];
    // Keep the last step's active set only as a guess; it is re-derived in the first sweep.
    p.active_secondaries = 0;
    for (int a = 0; a < p.num_secondaries; ++a) {
      if (ws.blocks[p.secondaries[a]].lambda.x() > 0.0) p.active_secondaries |= 1u << a;
    }
  }
}

// Delassus block J_a H^-1 J_b^T between two blocks of one leg: W_a^T W_b + K_a Jl_b^T.
Mat3 CrossDelassus(const ConstraintBlock& a, const ConstraintBlock& b) {
  Mat3 G = a.W.transpose() * b.W;
  G.noalias() += a.K * b.Jl.transpose();
  return G;
}

// Sweeps of plain Gauss-Seidel before a step that has not converged forms its leg groups: nearly
// every step converges well before (bench: 4-8 sweeps), and the group solve costs several times a
// contact's, so only the steps that need it pay for it. (With model.options.contact_iterations at
// or below kLegGroupEarlySweeps, no step forms them.)
constexpr int kLegGroupSweeps = 50;
// A step forms them earlier, after at least kLegGroupTrendSweeps sweeps, when its residual's
// trend over the last kLegGroupTrendSpan sweeps says plain sweeps would not converge by
// kLegGroupSweeps: those are the steps that cycle on a leg's foot and shank contacts (a rank-5
// pair on one body, ConstraintBlock). Under the bench's random targets, the steps that went on
// to 50 sweeps had lost a median 24 % (rough) and 36 % (flat) of their residual over sweeps 8-12,
// the ones converging within 13-49 sweeps 87 % and 94 %; waiting for sweep 50 cost the former
// 23 % (rough) and 10 % (flat) of all sweeps.
constexpr int kLegGroupTrendSweeps = 12;
constexpr int kLegGroupTrendSpan = 4;
// Before either, a step still far from converged after kLegGroupEarlySweeps sweeps (residual
// above kLegGroupEarlyResidual tolerances: most steps converge in 4-5) forms its leg groups with
// the cheap solve, the last sweep's mode only (SolveLegGroup's last_mode_only), which costs about
// what the group's contacts' own solves do; the full mode search starts where it did before.
// These are mostly steps with a thigh or shank contact on a leg whose foot is down, which plain
// sweeps converge slowly (a 4.7 % tail of the flat bench's steps took ~21 sweeps, 18.5 % of all
// sweeps). Measured on the fixed-work probe (pinned, median of 9 pairs): mean sweeps 5.33 -> 4.78
// (flat), 5.34 -> 4.80 (rough); wall time -7.2 % flat, -4.9 % rough. From sweep 4 the same, from
// 3 +1.3 % flat.
constexpr int kLegGroupEarlySweeps = 5;
constexpr double kLegGroupEarlyResidual = 100.0;

// Whether a residual falling from `before` to `now` over kLegGroupTrendSpan sweeps, at the same
// rate, stays above `tolerance` until sweep kLegGroupSweeps (`done` sweeps so far).
bool TrendMissesTolerance(double before, double now, double tolerance, int done) {
  if (!(now < before)) return true;  // not falling
  const double sweeps_needed =
      kLegGroupTrendSpan * std::log(tolerance / now) / std::log(now / before);
  return done + sweeps_needed > kLegGroupSweeps;
}

// Dissolves every leg group: each block is solved alone or with its foot's secondaries.
void ClearLegGroups(ContactSolverWorkspace* ws) {
  for (LegGroup& g : ws->leg_groups) g.cones = 0;
  for (int i = 0; i < ws->num_blocks; ++i) {
    ws->blocks[i].group_primary = -1;
    ws->blocks[i].num_group_bodies = 0;
  }
}

// Puts up to kMaxLegGroupCones - 1 contacts of a leg's thigh and shank shapes (the first ones)
// into a leg group with the leg's foot, if the foot touches too (ConstraintBlock), and fills the
// group's Delassus matrix. After GroupFootContacts; joint-limit blocks are never grouped.
void GroupLegContacts(Data* data) {
  ContactSolverWorkspace& ws = data->solver;
  std::array<int, kNumLegs> foot;
  foot.fill(-1);
  ClearLegGroups(&ws);
  for (int i = 0; i < ws.num_blocks; ++i) {
    const ConstraintBlock& blk = ws.blocks[i];
    if (blk.contact < 0) continue;  // a joint limit
    const int leg = data->contacts.contacts[blk.contact].leg;
    if (leg >= 0 && blk.primary < 0) foot[leg] = i;
  }
  for (int i = 0; i < ws.num_blocks; ++i) {
    ConstraintBlock& blk = ws.blocks[i];
    if (blk.contact < 0) continue;
    if (blk.leg < 0 || data->contacts.contacts[blk.contact].leg >= 0) continue;
    const int f = foot[blk.leg];
    if (f < 0 || ws.blocks[f].num_group_bodies == kMaxLegGroupCones - 1) continue;
    ConstraintBlock& p = ws.blocks[f];
    p.group_bodies[p.num_group_bodies++] = i;
    blk.group_primary = f;
  }
  for (int l = 0; l < kNumLegs; ++l) {
    if (foot[l] < 0 || ws.blocks[foot[l]].num_group_bodies == 0) continue;
    LegGroup& g = ws.leg_groups[l];
    const std::array<ConstraintBlock*, kMaxLegGroupCones> cone = GroupCones(&ws, foot[l]);
    const ConstraintBlock& p = *cone[0];
    const int k = 1 + p.num_group_bodies, m = p.num_secondaries;
    g.cones = k;
    g.rows = 3 * k + m;
    g.exact = true;
    g.G.setZero();
    for (int a = 0; a < k; ++a) {
      g.G.block<3, 3>(3 * a, 3 * a) = cone[a]->G;
      for (int b = a + 1; b < k; ++b) {
        const Mat3 G_ab = CrossDelassus(*cone[a], *cone[b]);
        g.G.block<3, 3>(3 * a, 3 * b) = G_ab;
        g.G.block<3, 3>(3 * b, 3 * a) = G_ab.transpose();
      }
      for (int s = 0; s < m; ++s) {
        const Vec3 G_as = CrossDelassus(*cone[a], ws.blocks[p.secondaries[s]]).col(0);
        g.G.block<3, 1>(3 * a, 3 * k + s) = G_as;
        g.G.block<1, 3>(3 * k + s, 3 * a) = G_as.transpose();
      }
    }
    g.G.block(3 * k, 3 * k, m, m) = p.G_ss.topLeftCorner(m, m);
    // The warm start's modes as the first guess.
    g.mode = 0;
    for (int a = 0, digit = 1; a < k; ++a, digit *= 3) {
      if (cone[a]->lambda.x() > 0.0) g.mode += digit * kStick;
    }
    g.mode += PowerOf3(k) * p.active_secondaries;
  }
}

// The exact solution of k <= 3 normal rows with Delassus G (k x k block used) and velocities c0
// without their impulses: lambda >= 0, c = c0 + G lambda >= t, complementary. By enumeration of
// the active sets (at most 8); if none is consistent (degenerate), rows clamped one by one.
Vec3 SolveNormalRows(const Mat3& G, const Vec3& c0, const Vec3& t, int k) {
  constexpr double kEps = 1e-10;
  for (unsigned set = 0; set < (1u << k); ++set) {
    int idx[3];
    int n = 0;
    for (int a = 0; a < k; ++a) {
      if (set & (1u << a)) idx[n++] = a;
    }
    // The active rows' system, padded with identity rows (whose solution is 0).
    Mat3 A = Mat3::Identity();
    Vec3 r = Vec3::Zero();
    for (int u = 0; u < n; ++u) {
      r[u] = t[idx[u]] - c0[idx[u]];
      for (int v = 0; v < n; ++v) A(u, v) = G(idx[u], idx[v]);
    }
    const Eigen::LLT<Mat3> llt(A);
    if (llt.info() != Eigen::Success) continue;
    // A (nearly) singular set, e.g. a foot's rows on opposite walls of a slot: its solution would
    // be two huge pushes cancelling to rounding error.
    bool conditioned = true;
    for (int u = 0; u < n && conditioned; ++u) {
      const double pivot = llt.matrixLLT()(u, u);
      conditioned = pivot * pivot > 1e-12 * A(u, u);
    }
    if (!conditioned) continue;
    const Vec3 x = llt.solve(r);
    Vec3 lambda = Vec3::Zero();
    bool consistent = true;
    for (int u = 0; u < n && consistent; ++u) {
      consistent = x[u] >= -kEps;
      lambda[idx[u]] = std::max(0.0, x[u]);
    }
    for (int a = 0; a < k && consistent; ++a) {
      if (!(set & (1u << a))) {
        consistent = c0[a] + G.row(a).dot(lambda) >= t[a] - kEps;
      }
    }
    if (consistent) return lambda;
  }
  Vec3 lambda = Vec3::Zero();
  for (int a = 0; a < k; ++a) {
    const double c = c0[a] + G.row(a).dot(lambda);
    lambda[a] = std::max(0.0, (t[a] - c) / G(a, a));
  }
  return lambda;
}

}  // namespace

void PointJacobian(const Model& model, const Data& data, int body, const Vec3& p_W,
                   Eigen::Matrix<double, 3, 6>* Jb, Mat3* Jl) {
  // Entry by entry: assembling the columns from Vec3 temporaries (Skew, cross products) stored
  // those as scalars and reloaded them as 16-byte vectors, which stalls on store forwarding
  // (two such reloads drew half of this function's samples on the flat bench).
  const Transform& X_WB = data.X_WB[0];
  const Vec3 r = p_W - X_WB.p;
  for (int k = 0; k < 3; ++k) {
    const double ax = X_WB.R(0, k), ay = X_WB.R(1, k), az = X_WB.R(2, k);
    (*Jb)(0, k) = ax;
    (*Jb)(1, k) = ay;
    (*Jb)(2, k) = az;
    // -r x R_k = R_k x r
    (*Jb)(0, 3 + k) = ay * r.z() - az * r.y();
    (*Jb)(1, 3 + k) = az * r.x() - ax * r.z();
    (*Jb)(2, 3 + k) = ax * r.y() - ay * r.x();
  }
  Jl->setZero();
  if (body == 0) return;
  const int leg = LegOfBody(body);
  for (int b = 1 + kJointsPerLeg * leg; b <= body; ++b) {
    const Transform& X_Wk = data.X_WB[b];
    const Vec3 a = X_Wk.R * model.joint_axis[b - 1];
    const Vec3 d = p_W - X_Wk.p;
    const int col = b - 1 - kJointsPerLeg * leg;
    (*Jl)(0, col) = a.y() * d.z() - a.z() * d.y();
    (*Jl)(1, col) = a.z() * d.x() - a.x() * d.z();
    (*Jl)(2, col) = a.x() * d.y() - a.y() * d.x();
  }
}

void BuildConstraints(const Model& model, const VecV& v_free, Data* data) {
  ContactSolverWorkspace& ws = data->solver;
  const double dt = model.options.dt;
  ws.num_blocks = 0;
  ws.w.setZero();
  for (Vec3& y : ws.y) y.setZero();

  // Contacts of each foot so far: its second and third (CollideFeet adds a foot's nearest
  // first) become the first's secondaries in GroupFootContacts (the same rule there), normal row
  // only, and are built so.
  std::array<int, kNumLegs> foot_contacts{};
  for (int c = 0; c < data->contacts.count; ++c) {
    const Contact& contact = data->contacts.contacts[c];
    ConstraintBlock& blk = ws.blocks[ws.num_blocks++];
    const int count = contact.leg >= 0 ? ++foot_contacts[contact.leg] : 0;
    const bool secondary = count >= 2 && count <= kMaxFootContacts;
    blk.rows = secondary ? 1 : 3;
    blk.contact = c;
    blk.joint = -1;
    blk.leg = LegOfBody(contact.body);
    blk.mu = contact.leg >= 0 ? data->foot_friction[contact.leg] : data->body_friction;
    // A gap may close within the step, no faster; overlap may not grow (its removal is the
    // position correction's job, which adds no kinetic energy).
    blk.target = contact.depth < 0.0 ? contact.depth / dt : 0.0;
    blk.frame = ContactFrame(contact.n_W);
    Mat36 Jb;
    Mat3 Jl;
    PointJacobian(model, *data, contact.body, contact.p_W, &Jb, &Jl);
    if (secondary) {
      blk.Jb.setZero();
      blk.Jl.setZero();
      blk.Jb.row(0).noalias() = contact.n_W.transpose() * Jb;
      blk.Jl.row(0).noalias() = contact.n_W.transpose() * Jl;
      FinishNormalRow(data->factor, v_free, &blk);
    } else {
      blk.Jb.noalias() = blk.frame * Jb;
      blk.Jl.noalias() = blk.frame * Jl;
      FinishBlock(data->factor, v_free, &blk);
    }
    // Warm start from the nearest previous contact of the same feature: same body point, a
    // normal within about 25 degrees (a foot in a stair corner has a tread and a riser contact
    // 4 cm apart on its sphere; neither may inherit the other's impulse).
    blk.lambda.setZero();
    double best = 0.02;  // m
    for (int p = 0; p < ws.num_previous; ++p) {
      const Contact& prev = ws.previous[p];
      if (prev.body != contact.body || prev.leg != contact.leg || prev.shape != contact.shape ||
          prev.n_W.dot(contact.n_W) < 0.9) {
        continue;
      }
      const double d = (prev.p_W - contact.p_W).norm();
      if (d < best) {
        best = d;
        blk.lambda = blk.frame * ws.previous_impulse_W[p];
      }
    }
  }

  GroupFootContacts(data);

  // Joint limits: one-sided, active when the free motion would cross the limit this step.
  for (int j = 0; j < kNumJoints && ws.num_blocks < kMaxConstraints; ++j) {
    const double q = data->q[7 + j];
    const double q_next = q + dt * v_free[6 + j];
    const bool lower = q_next < model.q_lower[j];
    const bool upper = q_next > model.q_upper[j];
    if (!lower && !upper) continue;
    ConstraintBlock& blk = ws.blocks[ws.num_blocks++];
    const double sign = lower ? 1.0 : -1.0;  // row sign * qd >= target
    blk.rows = 1;
    blk.contact = -1;
    blk.joint = j;
    blk.leg = LegOfJoint(j);
    blk.mu = 0.0;
    blk.primary = -1;  // the slot may have held a foot's secondary or primary last step
    blk.num_secondaries = 0;
    const double gap = sign * ((lower ? model.q_lower[j] : model.q_upper[j]) - q);  // <= 0 inside
    blk.target = gap <= 0.0 ? gap / dt : model.options.penetration_recovery * gap / dt;
    blk.Jb.setZero();
    blk.Jl.setZero();
    blk.Jl(0, j % kJointsPerLeg) = sign;
    FinishBlock(data->factor, v_free, &blk);
    blk.lambda.setZero();
  }

  // No leg groups until the sweeps fail to converge (SolveConstraints); this also clears what
  // the joint-limit blocks' slots held.
  ClearLegGroups(&ws);

  // Seed the accumulated velocities with the warm-start impulses.
  for (int i = 0; i < ws.num_blocks; ++i) Accumulate(ws.blocks[i], ws.blocks[i].lambda, &ws);
}

// Geometric extrapolation of a slowly converging solve. Where the sweeps' active set has
// settled, one sweep is an affine map of the impulses, lambda_k+1 - lambda* = M (lambda_k -
// lambda*), and once M's slowest mode dominates, every sweep shrinks the change by its ratio rho:
// delta_k+1 = rho delta_k, so the sweeps still to come add up to delta_k rho / (1 - rho). When
// the residual (the largest change of a sweep) has fallen by the same ratio over the last three
// sweeps (to kExtrapolationAgreement), in [kMinExtrapolationRatio, kMaxExtrapolationRatio], that
// sum is added at once, each block's impulse projected back into its cone (a normal row's onto
// lambda >= 0), and the sweeps go on from there: the convergence test is the same (a whole sweep
// that changes no impulse by more than the tolerance), so the answer is as exact, only reached
// sooner. Under the throughput bench's random targets the steps that converge slowly (a kneeling
// robot's sliding feet and shank contacts: ratios of 0.85-0.97 over 50-200 sweeps) are 4 % of the
// rough steps and a sixth of its time; with this, the rough probe's wall time is 4-7 % shorter,
// stairs' and flat's 1 % (the same build with contact_extrapolation off, 7-9 pairs each), and
// ContactTest.ExtrapolationReachesTheSameVelocitiesInFewerSweeps counts 38 % fewer sweeps on the
// slow steps. Not before sweep kExtrapolationSweeps (the ratio of the first sweeps says little),
// nor within kExtrapolationGap sweeps of the last one (its jump disturbs the ratios).
constexpr int kExtrapolationSweeps = 4;
constexpr int kExtrapolationGap = 3;
constexpr double kExtrapolationAgreement = 0.05;
constexpr double kMinExtrapolationRatio = 0.5;
constexpr double kMaxExtrapolationRatio = 0.995;
constexpr double kMaxExtrapolationFactor = 20.0;  // rho / (1 - rho) at rho = 0.952
// An extrapolation whose sweeps have not halved the residual it was taken at within this many
// sweeps is taken back (the impulses it started from restored) and the step extrapolates no
// more: from where it landed the sweeps can settle into a cycle that the plain sweeps from its
// starting point do not. Further extrapolations before that check belong to the first one's
// chain and are judged with it: when each started a check of its own, a chain every
// kExtrapolationGap sweeps, each jump raising the residual 3-4 fold, never came to one (the
// probe's random targets: 0-9 steps in 80k, on rough, stairs and flat, whose plain sweeps
// converge, mostly in 11-50, ended at 3e-6 - 1.7 N s after contact_iterations sweeps).
constexpr int kExtrapolationCheckSweeps = 6;
// A solve that has extrapolated and then gone this many sweeps without a new lowest residual is
// given up: the step solves again from the start without extrapolation (engine/step.cc), so it
// converges wherever the plain sweeps do, unless the extrapolated sweeps were still making
// progress at contact_iterations (1 step in 320k of the probe, whose plain sweeps took 499). Most
// of the steps given up are ones that the plain sweeps do not converge on either; for them this
// bounds what the first try costs.
constexpr int kExtrapolationStallSweeps = 25;

// Adds factor (lambda - before) to every block's impulse, projected into its cone.
void ExtrapolateImpulses(const std::array<Vec3, kMaxConstraints>& before, double factor,
                         ContactSolverWorkspace* ws) {
  for (int i = 0; i < ws->num_blocks; ++i) {
    ConstraintBlock& blk = ws->blocks[i];
    Vec3 next = blk.lambda + factor * (blk.lambda - before[i]);
    if (blk.rows == 3) {
      next.x() = std::max(0.0, next.x());
      const double tangential = next.tail<2>().norm(), limit = blk.mu * next.x();
      if (tangential > limit) next.tail<2>() *= tangential > 0.0 ? limit / tangential : 0.0;
    } else {  // a secondary's or a joint limit's normal row
      next = Vec3(std::max(0.0, next.x()), 0.0, 0.0);
    }
    Accumulate(blk, next - blk.lambda, ws);
    blk.lambda = next;
  }
}

VecV SolveConstraints(const Model& model, Data* data, bool allow_extrapolation) {
  ContactSolverWorkspace& ws = data->solver;
  ws.iterations = 0;
  ws.residual = 0.0;
  ws.extrapolations = 0;
  if (ws.num_blocks == 0) return VecV::Zero();
  // The residuals of the last kLegGroupTrendSpan sweeps, sweep k's at k % kLegGroupTrendSpan.
  std::array<double, kLegGroupTrendSpan> recent{};
  // Geometric extrapolation (ExtrapolateImpulses): the impulses before the sweep, the last
  // sweeps' residual ratios, the sweep of the last extrapolation.
  std::array<Vec3, kMaxConstraints> before;
  double ratio = 0.0, previous_ratio = 0.0;
  int last_extrapolation = -kExtrapolationGap;
  bool extrapolate = model.options.contact_extrapolation && allow_extrapolation;
  // The impulses the pending chain's first extrapolation started from, the residual it was taken
  // at and its sweep, until the chain's check (kExtrapolationCheckSweeps); the lowest residual
  // since the start or the last rollback, and its sweep (kExtrapolationStallSweeps).
  std::array<Vec3, kMaxConstraints> rollback;
  double rollback_residual = 0.0;
  bool check_pending = false;
  int check_sweep = 0;
  double lowest_residual = std::numeric_limits<double>::infinity();
  int lowest_sweep = 0;
  bool grouped = false;      // leg groups with the full mode search
  bool early_group = false;  // leg groups formed early, the last mode only (kLegGroupEarlySweeps)
  for (int sweep = 0; sweep < model.options.contact_iterations; ++sweep) {
    if (sweep > 0) {
      // Not converged after `sweep` sweeps: leg groups now? (LegGroup, kLegGroupTrendSweeps.)
      double& slot = recent[(sweep - 1) % kLegGroupTrendSpan];  // sweep - 1 - span's, then ours
      if (!grouped &&
          (sweep == kLegGroupSweeps ||
           (sweep >= kLegGroupTrendSweeps &&
            TrendMissesTolerance(slot, ws.residual, model.options.contact_tolerance, sweep)))) {
        if (!early_group) GroupLegContacts(data);  // else the early groups go on, now in full
        early_group = false;
        grouped = true;
      } else if (!grouped && !early_group && sweep >= kLegGroupEarlySweeps &&
                 ws.residual > kLegGroupEarlyResidual * model.options.contact_tolerance) {
        GroupLegContacts(data);
        early_group = true;
      }
      slot = ws.residual;
    }
    const bool may_extrapolate = extrapolate && sweep + 1 >= kExtrapolationSweeps;
    if (may_extrapolate) {
      for (int i = 0; i < ws.num_blocks; ++i) before[i] = ws.blocks[i].lambda;
    }
    double largest = 0.0;
    for (int i = 0; i < ws.num_blocks; ++i) {
      ConstraintBlock& blk = ws.blocks[i];
      if (blk.primary >= 0 || blk.group_primary >= 0) continue;  // solved with its primary
      if (blk.num_group_bodies > 0) {
        // The leg group together (ConstraintBlock, LegGroup).
        LegGroup& group = ws.leg_groups[blk.leg];
        const std::array<ConstraintBlock*, kMaxLegGroupCones> cone = GroupCones(&ws, i);
        const int k = group.cones;
        GroupVec old = GroupVec::Zero(), c = GroupVec::Zero();
        for (int cc = 0; cc < k; ++cc) {
          old.segment<3>(3 * cc) = cone[cc]->lambda;
          c.segment<3>(3 * cc) = BlockVelocity(ws, *cone[cc]);
        }
        for (int a = 0; a < blk.num_secondaries; ++a) {
          const ConstraintBlock& sec = ws.blocks[blk.secondaries[a]];
          old[3 * k + a] = sec.lambda.x();
          c[3 * k + a] = NormalVelocity(ws, sec);
        }
        const GroupVec c0 = c - group.G * old;
        GroupVec next = old;
        SolveLegGroup(c0, i, early_group, &ws, &group, &next);
        for (int cc = 0; cc < k; ++cc) {
          const Vec3 delta = next.segment<3>(3 * cc) - old.segment<3>(3 * cc);
          Accumulate(*cone[cc], delta, &ws);
          cone[cc]->lambda = next.segment<3>(3 * cc);
          largest = std::max(largest, delta.cwiseAbs().maxCoeff());
        }
        for (int a = 0; a < blk.num_secondaries; ++a) {
          ConstraintBlock& sec = ws.blocks[blk.secondaries[a]];
          const double d = next[3 * k + a] - old[3 * k + a];
          AccumulateNormal(sec, d, &ws);
          sec.lambda.x() = next[3 * k + a];
          largest = std::max(largest, std::abs(d));
        }
        continue;
      }
      if (blk.num_secondaries > 0) {
        const int m = blk.num_secondaries;
        SecondaryVec old_s = SecondaryVec::Zero(), c_s = SecondaryVec::Zero();
        for (int a = 0; a < m; ++a) {
          const ConstraintBlock& sec = ws.blocks[blk.secondaries[a]];
          old_s[a] = sec.lambda.x();
          c_s[a] = NormalVelocity(ws, sec);
        }
        const Vec3 c0_p = BlockVelocity(ws, blk) - blk.G * blk.lambda - blk.G_ps * old_s;
        const SecondaryVec c0_s = c_s - blk.G_ps.transpose() * blk.lambda - blk.G_ss * old_s;
        Vec3 next_p = blk.lambda;
        SecondaryVec next_s = old_s;
        SolveFootGroup(ws, c0_p, c0_s, &blk, &next_p, &next_s);
        const Vec3 delta = next_p - blk.lambda;
        Accumulate(blk, delta, &ws);
        blk.lambda = next_p;
        largest = std::max(largest, delta.cwiseAbs().maxCoeff());
        for (int a = 0; a < m; ++a) {
          ConstraintBlock& sec = ws.blocks[blk.secondaries[a]];
          const double d = next_s[a] - old_s[a];
          AccumulateNormal(sec, d, &ws);
          sec.lambda.x() = next_s[a];
          largest = std::max(largest, std::abs(d));
        }
        continue;
      }
      const Vec3 c = BlockVelocity(ws, blk);
      Vec3 next;
      if (blk.rows == 3) {
        const Vec3 c0 = c - blk.G * blk.lambda;
        next = SolveContact(blk.G, blk.G_inv, c0, &blk);
      } else {
        const double c0 = c.x() - blk.G(0, 0) * blk.lambda.x();
        next = Vec3(std::max(0.0, (blk.target - c0) / blk.G(0, 0)), 0.0, 0.0);
      }
      const Vec3 delta = next - blk.lambda;
      Accumulate(blk, delta, &ws);
      blk.lambda = next;
      largest = std::max(largest, delta.cwiseAbs().maxCoeff());
    }
    const double previous_residual = ws.residual;
    ws.iterations = sweep + 1;
    ws.residual = largest;
    if (largest <= model.options.contact_tolerance) break;
    if (largest < lowest_residual) {
      lowest_residual = largest;
      lowest_sweep = sweep;
    } else if (ws.extrapolations > 0 && sweep - lowest_sweep >= kExtrapolationStallSweeps) {
      break;
    }
    previous_ratio = ratio;
    ratio = sweep > 0 ? largest / previous_residual : 0.0;
    if (check_pending && largest <= 0.5 * rollback_residual) {
      check_pending = false;  // passed
    } else if (check_pending && sweep - check_sweep >= kExtrapolationCheckSweeps) {
      check_pending = false;
      for (int i = 0; i < ws.num_blocks; ++i) {
        ConstraintBlock& blk = ws.blocks[i];
        Accumulate(blk, rollback[i] - blk.lambda, &ws);
        blk.lambda = rollback[i];
      }
      extrapolate = false;
      lowest_residual = std::numeric_limits<double>::infinity();
      continue;
    }
    if (may_extrapolate && sweep - last_extrapolation >= kExtrapolationGap &&
        ratio >= kMinExtrapolationRatio && ratio <= kMaxExtrapolationRatio &&
        std::abs(ratio - previous_ratio) < kExtrapolationAgreement) {
      // An extrapolation while the last one's check is pending belongs to its chain: the check
      // stays that of the chain's first one (with each taking over, extrapolations every
      // kExtrapolationGap sweeps would never come to a check).
      if (!check_pending) {
        for (int i = 0; i < ws.num_blocks; ++i) rollback[i] = ws.blocks[i].lambda;
        rollback_residual = largest;
        check_sweep = sweep;
        check_pending = true;
      }
      ExtrapolateImpulses(before, std::min(kMaxExtrapolationFactor, ratio / (1.0 - ratio)), &ws);
      last_extrapolation = sweep;
      ++ws.extrapolations;
    }
  }
  // The sums the sweeps kept, w = sum_i W_i lambda_i and y_l = sum Jl_i^T lambda_i, are the
  // forward half of H^-1 J^T lambda (arrow_factor.h).
  return SolveMassMatrixFromForward(data->factor, ws.w, ws.y);
}

VecV PositionCorrection(const Model& model, const Data& data) {
  const ContactSolverWorkspace& ws = data.solver;
  const double slop = model.options.penetration_slop;
  const double dt = model.options.dt;
  // Normal rows only: a small Gauss-Seidel on the scalar Delassus entries with the same
  // structure, lambda_p >= 0, target normal pseudo-velocity recovery * (depth - slop) / dt. A
  // contact within the slop may not be pushed deeper (target 0); a gap may close by what the new
  // velocity c_n leaves of it (target depth / dt - c_n <= 0), so that a foot pushed out of one
  // wall of a narrow slot may move towards the other.
  std::array<double, kMaxConstraints> target;
  bool any = false;
  for (int i = 0; i < ws.num_blocks; ++i) {
    const ConstraintBlock& blk = ws.blocks[i];
    target[i] = 0.0;
    if (blk.contact < 0) continue;
    const double depth = data.contacts.contacts[blk.contact].depth;
    const double excess = depth - slop;
    if (excess > 0.0) {
      target[i] = model.options.penetration_recovery * excess / dt;
      any = true;
    } else if (depth < 0.0) {
      target[i] = std::min(0.0, depth / dt - NormalVelocity(ws, blk));
    }
  }
  if (!any) return VecV::Zero();
  std::array<Vec3, kMaxConstraints> lambda;
  Vec6 w = Vec6::Zero();
  std::array<Vec3, kNumLegs> y;
  for (Vec3& v : y) v.setZero();
  for (int i = 0; i < ws.num_blocks; ++i) lambda[i].setZero();
  for (int sweep = 0; sweep < model.options.contact_iterations; ++sweep) {
    double largest = 0.0;
    for (int i = 0; i < ws.num_blocks; ++i) {
      const ConstraintBlock& blk = ws.blocks[i];
      if (blk.contact < 0 || blk.primary >= 0) continue;
      if (blk.num_secondaries > 0) {
        // The foot's normal rows together (see ConstraintBlock).
        const int k = 1 + blk.num_secondaries;
        std::array<int, kMaxFootContacts> rows{i};
        for (int a = 0; a < blk.num_secondaries; ++a) rows[1 + a] = blk.secondaries[a];
        Mat3 G = Mat3::Identity();
        G(0, 0) = blk.G(0, 0);
        for (int a = 0; a < blk.num_secondaries; ++a) {
          G(0, 1 + a) = G(1 + a, 0) = blk.G_ps(0, a);
          for (int b = 0; b < blk.num_secondaries; ++b) G(1 + a, 1 + b) = blk.G_ss(a, b);
        }
        Vec3 c0 = Vec3::Zero(), t = Vec3::Zero(), old = Vec3::Zero();
        for (int u = 0; u < k; ++u) {
          const ConstraintBlock& r = ws.blocks[rows[u]];
          c0[u] = r.W.col(0).dot(w) + r.K.row(0).dot(y[r.leg]);
          t[u] = target[rows[u]];
          old[u] = lambda[rows[u]].x();
        }
        c0 -= G * old;  // rows past k: identity and zeros
        const Vec3 next = SolveNormalRows(G, c0, t, k);
        for (int u = 0; u < k; ++u) {
          const ConstraintBlock& r = ws.blocks[rows[u]];
          const double delta = next[u] - old[u];
          w.noalias() += r.W.col(0) * delta;
          y[r.leg].noalias() += r.Jl.row(0).transpose() * delta;
          lambda[rows[u]].x() = next[u];
          largest = std::max(largest, std::abs(delta));
        }
        continue;
      }
      double c = blk.W.col(0).dot(w);
      if (blk.leg >= 0) c += blk.K.row(0).dot(y[blk.leg]);
      const double c0 = c - blk.G(0, 0) * lambda[i].x();
      const double next = std::max(0.0, (target[i] - c0) / blk.G(0, 0));
      const double delta = next - lambda[i].x();
      w.noalias() += blk.W.col(0) * delta;
      if (blk.leg >= 0) y[blk.leg].noalias() += blk.Jl.row(0).transpose() * delta;
      lambda[i].x() = next;
      largest = std::max(largest, std::abs(delta));
    }
    if (largest <= model.options.contact_tolerance) break;
  }
  return SolveMassMatrixFromForward(data.factor, w, y);
}

void StoreContactResults(const Model& model, Data* data) {
  ContactSolverWorkspace& ws = data->solver;
  const double inv_dt = 1.0 / model.options.dt;
  for (int l = 0; l < kNumLegs; ++l) {
    data->foot_force_W[l].setZero();
    data->foot_contact[l] = false;
  }
  for (Vec3& f : data->body_contact_force_W) f.setZero();
  data->joint_limit_torque.setZero();
  ws.num_previous = 0;
  for (int i = 0; i < ws.num_blocks; ++i) {
    const ConstraintBlock& blk = ws.blocks[i];
    if (blk.contact < 0) {
      data->joint_limit_torque[blk.joint] =
          blk.Jl(0, blk.joint % kJointsPerLeg) * blk.lambda.x() * inv_dt;
      continue;
    }
    const Contact& contact = data->contacts.contacts[blk.contact];
    const Vec3 impulse_W = blk.frame.transpose() * blk.lambda;
    data->contact_force_W[blk.contact] = impulse_W * inv_dt;
    data->body_contact_force_W[contact.body] += impulse_W * inv_dt;
    if (contact.leg >= 0) {
      data->foot_force_W[contact.leg] += impulse_W * inv_dt;
      data->foot_contact[contact.leg] = data->foot_contact[contact.leg] || blk.lambda.x() > 0.0;
    }
    ws.previous[ws.num_previous] = contact;
    ws.previous_impulse_W[ws.num_previous] = impulse_W;
    ++ws.num_previous;
  }
}

}  // namespace springbok::engine
