#include "engine/kinematics.h"

#include <Eigen/Geometry>
#include <cmath>

#include "engine/leg_lanes.h"

namespace springbok::engine {

Mat3 BaseRotation(const VecQ& q) {
  return Eigen::Quaterniond(q[3], q[4], q[5], q[6]).toRotationMatrix();
}

void ForwardKinematics(const Model& model, Data* data) {
  using lanes::Lanes;
  using lanes::Mat3L;
  using lanes::Vec3L;
  const VecQ& q = data->q;
  const VecV& v = data->v;
  data->X_PB[0] = {BaseRotation(q), q.head<3>()};
  data->X_WB[0] = data->X_PB[0];
  data->v_body[0] = {v.segment<3>(0), v.segment<3>(3)};

  // The four legs in lockstep, one lane each (engine/leg_lanes.h), level k = 0 (HAA) to 2 (KFE):
  // BM_ForwardKinematics 0.58 us per call with a loop over the joints, 0.26 us in lanes, of
  // which the twelve sin/cos pairs are about half.
  Mat3L R_Wp = lanes::Broadcast(data->X_WB[0].R);
  Vec3L p_Wp = lanes::Broadcast(data->X_WB[0].p);
  Vec3L v_lin = lanes::Broadcast(data->v_body[0].lin);
  Vec3L v_ang = lanes::Broadcast(data->v_body[0].ang);
  for (int k = 0; k < kJointsPerLeg; ++k) {
    const Vec3L a =
        lanes::PerLeg3([&](int l) -> const Vec3& { return model.joint_axis[LegJoint(l, k)]; });
    const Vec3L p_PB =
        lanes::PerLeg3([&](int l) -> const Vec3& { return model.joint_offset[LegJoint(l, k)]; });
    const Lanes angle = lanes::PerLeg([&](int l) { return q[7 + LegJoint(l, k)]; });
    Lanes s, c;
    lanes::SinCos(angle, &s, &c);
    // Rodrigues' formula, as AxisAngle(): R = c 1 + s [a]x + (1 - c) a a^T.
    const Lanes one_c = 1.0 - c;
    const Lanes av[3] = {a.x, a.y, a.z};
    Mat3L R;
    for (int r = 0; r < 3; ++r) {
      for (int col = 0; col < 3; ++col) R.m[r][col] = one_c * av[r] * av[col];
    }
    R.m[0][1] -= s * a.z;
    R.m[0][2] += s * a.y;
    R.m[1][0] += s * a.z;
    R.m[1][2] -= s * a.x;
    R.m[2][0] -= s * a.y;
    R.m[2][1] += s * a.x;
    for (int r = 0; r < 3; ++r) R.m[r][r] += c;
    // X_WB = X_Wp X_PB.
    const Mat3L R_W = R_Wp * R;
    const Vec3L p_W = p_Wp + R_Wp * p_PB;
    // The axis is invariant under its own rotation, so S_b = (0, axis) in the body frame too:
    // v_b = X_PB^-1 v_parent + (0, axis qd).
    const Vec3L lin = lanes::TransposeTimes(R, v_lin - lanes::Cross(p_PB, v_ang));
    const Vec3L ang = lanes::TransposeTimes(R, v_ang) +
                      a * lanes::PerLeg([&](int l) { return v[6 + LegJoint(l, k)]; });
    for (int l = 0; l < kNumLegs; ++l) {
      const int b = LegBody(l, k);
      lanes::StoreLane(R, l, &data->X_PB[b].R);
      data->X_PB[b].p = model.joint_offset[LegJoint(l, k)];
      lanes::StoreLane(R_W, l, &data->X_WB[b].R);
      lanes::StoreLane(p_W, l, &data->X_WB[b].p);
      lanes::StoreLane(lin, l, &data->v_body[b].lin);
      lanes::StoreLane(ang, l, &data->v_body[b].ang);
    }
    R_Wp = R_W;
    p_Wp = p_W;
    v_lin = lin;
    v_ang = ang;
  }
  for (int l = 0; l < kNumLegs; ++l) {
    data->p_WF[l] = data->X_WB[LegBody(l, 2)].ActPoint(model.foot_offset[l]);
  }
}

void BodyVelocities(const Model& model, const Data& data, const VecV& v,
                    std::array<Motion, kNumBodies>* v_body) {
  using lanes::Mat3L;
  using lanes::Vec3L;
  (*v_body)[0] = {v.segment<3>(0), v.segment<3>(3)};
  // The four legs in lockstep, as ForwardKinematics' velocity half (the same operations).
  Vec3L v_lin = lanes::Broadcast((*v_body)[0].lin);
  Vec3L v_ang = lanes::Broadcast((*v_body)[0].ang);
  for (int k = 0; k < kJointsPerLeg; ++k) {
    const Mat3L R =
        lanes::PerLeg33([&](int l) -> const Mat3& { return data.X_PB[LegBody(l, k)].R; });
    const Vec3L a =
        lanes::PerLeg3([&](int l) -> const Vec3& { return model.joint_axis[LegJoint(l, k)]; });
    const Vec3L p_PB =
        lanes::PerLeg3([&](int l) -> const Vec3& { return data.X_PB[LegBody(l, k)].p; });
    const Vec3L lin = lanes::TransposeTimes(R, v_lin - lanes::Cross(p_PB, v_ang));
    const Vec3L ang = lanes::TransposeTimes(R, v_ang) +
                      a * lanes::PerLeg([&](int l) { return v[6 + LegJoint(l, k)]; });
    for (int l = 0; l < kNumLegs; ++l) {
      const int b = LegBody(l, k);
      lanes::StoreLane(lin, l, &(*v_body)[b].lin);
      lanes::StoreLane(ang, l, &(*v_body)[b].ang);
    }
    v_lin = lin;
    v_ang = ang;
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
