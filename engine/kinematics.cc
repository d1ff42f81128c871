#include "engine/kinematics.h"

#include <Eigen/Geometry>

namespace springbok::engine {

Mat3 BaseRotation(const VecQ& q) {
  return Eigen::Quaterniond(q[3], q[4], q[5], q[6]).toRotationMatrix();
}

void ForwardKinematics(const Model& model, Data* data) {
  const VecQ& q = data->q;
  const VecV& v = data->v;
  data->X_PB[0] = {BaseRotation(q), q.head<3>()};
  data->X_WB[0] = data->X_PB[0];
  data->v_body[0] = {v.segment<3>(0), v.segment<3>(3)};
  for (int j = 0; j < kNumJoints; ++j) {
    const int b = j + 1;
    const int parent = ParentBody(b);
    const Vec3& axis = model.joint_axis[j];
    data->X_PB[b] = {AxisAngle(axis, q[7 + j]), model.joint_offset[j]};
    data->X_WB[b] = data->X_WB[parent] * data->X_PB[b];
    // The axis is invariant under its own rotation, so S_b = (0, axis) in the body frame too.
    Motion vb = data->X_PB[b].ActInv(data->v_body[parent]);
    vb.ang += axis * v[6 + j];
    data->v_body[b] = vb;
  }
  for (int l = 0; l < kNumLegs; ++l) {
    data->p_WF[l] = data->X_WB[1 + kJointsPerLeg * l + 2].ActPoint(model.foot_offset[l]);
  }
}

void FootJacobians(const Model& model, Data* data) {
  const Transform& X_WB = data->X_WB[0];
  for (int l = 0; l < kNumLegs; ++l) {
    const Vec3& p_WF = data->p_WF[l];
    // v_WF = R_WB v_B + (R_WB w_B) x (p_WF - p_WB) + sum_k (R_Wk a_k) x (p_WF - p_Wk) qd_k
    data->J_foot_base[l].leftCols<3>() = X_WB.R;
    data->J_foot_base[l].rightCols<3>() = -Skew(p_WF - X_WB.p) * X_WB.R;
    for (int k = 0; k < kJointsPerLeg; ++k) {
      const int j = kJointsPerLeg * l + k;
      const Transform& X_Wk = data->X_WB[j + 1];
      data->J_foot_leg[l].col(k) = (X_Wk.R * model.joint_axis[j]).cross(p_WF - X_Wk.p);
    }
  }
}

}  // namespace springbok::engine
