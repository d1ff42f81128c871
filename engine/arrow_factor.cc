#include "engine/arrow_factor.h"

namespace springbok::engine {

bool FactorMassMatrix(const MatV& M, const VecJ& joint_diag, ArrowFactor* factor) {
  Mat6 S = M.topLeftCorner<6, 6>();
  for (int l = 0; l < kNumLegs; ++l) {
    const int o = 6 + kJointsPerLeg * l;
    Mat3 D = M.block<3, 3>(o, o);
    D.diagonal() += joint_diag.segment<3>(kJointsPerLeg * l);
    // D_l is a small SPD block: the closed-form inverse is exact to rounding and branch-free.
    const double det = D.determinant();
    if (!(det > 0.0)) return false;
    factor->D_inv[l] = D.inverse();
    const Eigen::Matrix<double, 6, 3> B = M.block<6, 3>(0, o);
    factor->B_D_inv[l] = B * factor->D_inv[l];
    S.noalias() -= factor->B_D_inv[l] * B.transpose();
  }
  factor->schur.compute(S);
  return factor->schur.info() == Eigen::Success;
}

VecV SolveMassMatrix(const ArrowFactor& factor, const VecV& r) {
  Vec6 rb = r.head<6>();
  for (int l = 0; l < kNumLegs; ++l) {
    rb.noalias() -= factor.B_D_inv[l] * r.segment<3>(6 + kJointsPerLeg * l);
  }
  VecV x;
  x.head<6>() = factor.schur.solve(rb);
  for (int l = 0; l < kNumLegs; ++l) {
    const int o = 6 + kJointsPerLeg * l;
    // x_l = D_l^-1 r_l - (B_l D_l^-1)^T x_b, since D_l is symmetric.
    x.segment<3>(o).noalias() = factor.D_inv[l] * r.segment<3>(o);
    x.segment<3>(o).noalias() -= factor.B_D_inv[l].transpose() * x.head<6>();
  }
  return x;
}

}  // namespace springbok::engine
