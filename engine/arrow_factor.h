// Factorisation and solves of the quadruped's arrow-structured mass matrix (see ArrowFactor in
// engine/data.h): four 3x3 leg blocks inverted, then a 6x6 Schur complement factored by
// Cholesky. About 3x fewer flops than a dense 18x18 Cholesky and no fill-in between legs.
#pragma once

#include "engine/data.h"
#include "engine/model.h"

namespace springbok::engine {

/// Factors H = M + diag(0_6, joint_diag), with M the mass matrix of MassMatrix and joint_diag >= 0
/// added on the joint diagonal (implicit PD and damping terms; zero for M itself). Only the
/// arrow blocks of M are read. Returns false if H is not positive definite (never the case for a
/// valid model).
bool FactorMassMatrix(const MatV& M, const VecJ& joint_diag, ArrowFactor* factor);

/// x = H^-1 r with the factorisation of FactorMassMatrix (kNv x 1).
VecV SolveMassMatrix(const ArrowFactor& factor, const VecV& r);

/// The second half of SolveMassMatrix: x = H^-1 r from z = L^-1 (r_b - sum_l B_l D_l^-1 r_l),
/// S = L L^T, and the legs' parts r_l of r. The contact solver accumulates exactly these for
/// r = J^T lambda (z = sum_i W_i lambda_i, r_l = sum_i Jl_i^T lambda_i, engine/contact.h), so it
/// gets the velocity change H^-1 J^T lambda without forming J^T lambda and solving again.
VecV SolveMassMatrixFromForward(const ArrowFactor& factor, const Vec6& z,
                                const std::array<Vec3, kNumLegs>& r_legs);

/// X = H^-1 R column by column, for a kNv x n block R (used for Delassus matrices).
template <int N>
Eigen::Matrix<double, kNv, N> SolveMassMatrix(const ArrowFactor& factor,
                                              const Eigen::Matrix<double, kNv, N>& R) {
  Eigen::Matrix<double, kNv, N> X;
  for (int c = 0; c < N; ++c) X.col(c) = SolveMassMatrix(factor, VecV(R.col(c)));
  return X;
}

}  // namespace springbok::engine
