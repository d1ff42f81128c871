#include "engine/crba.h"

namespace springbok::engine {

void MassMatrix(const Model& model, Data* data) {
  // Composite inertias, leaves first: I^c_parent += X_PB I^c_b X_PB^-1 (in the parent's frame).
  for (int b = 0; b < kNumBodies; ++b) data->I_composite[b] = model.inertia[b];
  for (int b = kNumBodies - 1; b >= 1; --b) {
    data->I_composite[ParentBody(b)] += Act(data->X_PB[b], data->I_composite[b]);
  }

  MatV& M = data->M;
  M.setZero();
  M.topLeftCorner<6, 6>() = data->I_composite[0].Matrix();
  for (int j = 0; j < kNumJoints; ++j) {
    const int b = j + 1;
    // F = I^c_b S_b, then carried towards the root: M(i, j) = S_i^T F for each ancestor i.
    Force F = data->I_composite[b] * Motion{Vec3::Zero(), model.joint_axis[j]};
    M(6 + j, 6 + j) = model.joint_axis[j].dot(F.ang);
    int k = b;
    while (ParentBody(k) != 0) {
      F = data->X_PB[k].Act(F);
      k = ParentBody(k);
      const double m_kj = model.joint_axis[k - 1].dot(F.ang);
      M(6 + k - 1, 6 + j) = m_kj;
      M(6 + j, 6 + k - 1) = m_kj;
    }
    F = data->X_PB[k].Act(F);  // into the base frame
    const Vec6 f = F.ToVector();
    M.block<6, 1>(0, 6 + j) = f;
    M.block<1, 6>(6 + j, 0) = f.transpose();
  }
}

}  // namespace springbok::engine
