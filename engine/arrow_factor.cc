#include "engine/arrow_factor.h"

#include "engine/cholesky6.h"
#include "engine/leg_lanes.h"

namespace springbok::engine {

// The four legs' blocks are factored in lockstep, one lane each (engine/leg_lanes.h):
// BM_MassMatrixSolve 0.33 us per call with a loop over the legs, 0.26 us in lanes.
bool FactorMassMatrix(const MatV& M, const VecJ& joint_diag, ArrowFactor* factor) {
  using lanes::Lanes;
  using lanes::PerLeg;
  auto offset = [](int l) { return 6 + kJointsPerLeg * l; };
  // D_l (symmetric: its upper triangle) with the joint diagonal added.
  auto d = [&](int r, int c) {
    return PerLeg([&](int l) { return M(offset(l) + r, offset(l) + c); });
  };
  auto diag = [&](int r) {
    return PerLeg([&](int l) { return joint_diag[kJointsPerLeg * l + r]; });
  };
  const Lanes d00 = d(0, 0) + diag(0), d11 = d(1, 1) + diag(1), d22 = d(2, 2) + diag(2);
  const Lanes d01 = d(0, 1), d02 = d(0, 2), d12 = d(1, 2);
  // D_l is a small SPD block: the closed-form inverse (adjugate / det) is exact to rounding and
  // branch-free.
  const Lanes c00 = d11 * d22 - d12 * d12, c01 = d02 * d12 - d01 * d22, c02 = d01 * d12 - d02 * d11;
  const Lanes det = d00 * c00 + d01 * c01 + d02 * c02;
  for (int l = 0; l < kNumLegs; ++l) {
    if (!(det[l] > 0.0)) return false;
  }
  const Lanes inv_det = 1.0 / det;
  const lanes::Sym3L D_inv = {c00 * inv_det,
                              (d00 * d22 - d02 * d02) * inv_det,
                              (d00 * d11 - d01 * d01) * inv_det,
                              c01 * inv_det,
                              c02 * inv_det,
                              (d01 * d02 - d00 * d12) * inv_det};
  // B_l D_l^-1 row by row (B_l = M(0:6, o:o+3)), and S = A - sum_l (B_l D_l^-1) B_l^T, of which
  // the upper triangle is summed over the legs.
  lanes::Vec3L B[6], BD[6];
  for (int r = 0; r < 6; ++r) {
    B[r] = {PerLeg([&](int l) { return M(r, offset(l)); }),
            PerLeg([&](int l) { return M(r, offset(l) + 1); }),
            PerLeg([&](int l) { return M(r, offset(l) + 2); })};
    BD[r] = D_inv * B[r];  // (B D^-1)_r. = D^-1 B_r. as D^-1 is symmetric
  }
  Mat6 S;
  for (int r = 0; r < 6; ++r) {
    for (int c = r; c < 6; ++c) {
      S(r, c) = M(r, c) - lanes::Sum(Dot(BD[r], B[c]));
      S(c, r) = S(r, c);
    }
  }
  for (int l = 0; l < kNumLegs; ++l) {
    factor->D_inv[l] = lanes::Lane(D_inv, l);
    for (int r = 0; r < 6; ++r) factor->B_D_inv[l].row(r) = lanes::Lane(BD[r], l).transpose();
  }
  // The fixed-size factorisation (engine/cholesky6.h; Eigen's LLT<Mat6> ran its general
  // unblocked kernel, 2 % of the flat bench's step). S is positive definite iff every pivot is.
  factor->schur_L = Cholesky6(S);
  for (int i = 0; i < 6; ++i) {
    if (!(factor->schur_L(i, i) > 0.0)) return false;
    factor->schur_inv_diag[i] = 1.0 / factor->schur_L(i, i);
  }
  return true;
}

VecV SolveMassMatrix(const ArrowFactor& factor, const VecV& r) {
  Vec6 rb = r.head<6>();
  std::array<Vec3, kNumLegs> r_legs;
  for (int l = 0; l < kNumLegs; ++l) {
    r_legs[l] = r.segment<3>(6 + kJointsPerLeg * l);
    rb.noalias() -= factor.B_D_inv[l] * r_legs[l];
  }
  // z = L^-1 rb by forward substitution, with the reciprocal diagonal (Eigen's LLT solve divides;
  // this is on every step's path several times).
  const Mat6& L = factor.schur_L;  // L in its lower triangle
  const Vec6& inv = factor.schur_inv_diag;
  for (int i = 0; i < 6; ++i) {
    double y = rb[i];
    for (int k = 0; k < i; ++k) y -= L(i, k) * rb[k];
    rb[i] = y * inv[i];
  }
  return SolveMassMatrixFromForward(factor, rb, r_legs);
}

VecV SolveMassMatrixFromForward(const ArrowFactor& factor, const Vec6& z,
                                const std::array<Vec3, kNumLegs>& r_legs) {
  // x_b = S^-1 (r_b - sum_l B_l D_l^-1 r_l) = L^-T z by back substitution.
  const Mat6& L = factor.schur_L;
  const Vec6& inv = factor.schur_inv_diag;
  VecV x;
  for (int i = 5; i >= 0; --i) {
    double y = z[i];
    for (int k = i + 1; k < 6; ++k) y -= L(k, i) * x[k];
    x[i] = y * inv[i];
  }
  for (int l = 0; l < kNumLegs; ++l) {
    const int o = 6 + kJointsPerLeg * l;
    // x_l = D_l^-1 r_l - (B_l D_l^-1)^T x_b, since D_l is symmetric.
    x.segment<3>(o).noalias() = factor.D_inv[l] * r_legs[l];
    x.segment<3>(o).noalias() -= factor.B_D_inv[l].transpose() * x.head<6>();
  }
  return x;
}

}  // namespace springbok::engine
