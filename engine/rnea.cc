#include "engine/rnea.h"

namespace springbok::engine {

VecV Rnea(const Model& model, Data* data, const VecV& vdot) {
  // Gravity enters as a fictitious upward acceleration of the base (Featherstone sec. 5.3):
  // a_0 = vdot_B - (R_WB^T g, 0).
  const Mat3& R_WB = data->X_WB[0].R;
  data->a_body[0] = {vdot.segment<3>(0) - R_WB.transpose() * model.options.gravity,
                     vdot.segment<3>(3)};
  const Motion& v0 = data->v_body[0];
  data->f_body[0] = model.inertia[0] * data->a_body[0] + CrossStar(v0, model.inertia[0] * v0);

  // Forward pass: a_b = X_PB^-1 a_parent + S qdd + v_b x S qd;  f_b = I a_b + v_b x* I v_b.
  for (int j = 0; j < kNumJoints; ++j) {
    const int b = j + 1;
    const Vec3& axis = model.joint_axis[j];
    const Motion& vb = data->v_body[b];
    const Motion s_qd{Vec3::Zero(), axis * data->v[6 + j]};
    Motion ab = data->X_PB[b].ActInv(data->a_body[ParentBody(b)]) + Cross(vb, s_qd);
    ab.ang += axis * vdot[6 + j];
    data->a_body[b] = ab;
    const Inertia& I = model.inertia[b];
    data->f_body[b] = I * ab + CrossStar(vb, I * vb);
  }

  // Backward pass: tau_j = S^T f_b; the parent takes the child's force.
  VecV tau;
  for (int b = kNumBodies - 1; b >= 1; --b) {
    const int j = b - 1;
    tau[6 + j] = model.joint_axis[j].dot(data->f_body[b].ang);
    data->f_body[ParentBody(b)] += data->X_PB[b].Act(data->f_body[b]);
  }
  tau.head<6>() = data->f_body[0].ToVector();
  return tau;
}

void BiasForces(const Model& model, Data* data) { data->bias = Rnea(model, data, VecV::Zero()); }

}  // namespace springbok::engine
