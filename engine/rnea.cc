#include "engine/rnea.h"

#include <array>

#include "engine/leg_lanes.h"

namespace springbok::engine {

// The legs run in lockstep, one lane each (engine/leg_lanes.h); only the base is scalar. Measured
// on the benchmark machine (BM_Rnea, CPU-time medians of one run): 0.37 us per call with a
// scalar loop over the 12 bodies, 0.11 us in lanes.
VecV Rnea(const Model& model, Data* data, const VecV& vdot) {
  using lanes::Lanes;
  using lanes::Mat3L;
  using lanes::Spatial6L;
  using lanes::Vec3L;

  // Gravity enters as a fictitious upward acceleration of the base (Featherstone sec. 5.3):
  // a_0 = vdot_B - (R_WB^T g, 0).
  const Mat3& R_WB = data->X_WB[0].R;
  data->a_body[0] = {vdot.segment<3>(0) - R_WB.transpose() * model.options.gravity,
                     vdot.segment<3>(3)};
  const Motion& v0 = data->v_body[0];
  data->f_body[0] = model.inertia[0] * data->a_body[0] + CrossStar(v0, model.inertia[0] * v0);

  // Forward pass, level k of all legs at once: a_b = X_PB^-1 a_parent + S qdd + v_b x S qd;
  // f_b = I a_b + v_b x* I v_b.
  std::array<Mat3L, kJointsPerLeg> R;  // X_PB of each level
  std::array<Vec3L, kJointsPerLeg> p, axis;
  std::array<Spatial6L, kJointsPerLeg> f;
  Spatial6L a_parent = lanes::Broadcast(data->a_body[0].lin, data->a_body[0].ang);
  for (int k = 0; k < kJointsPerLeg; ++k) {
    R[k] = lanes::PerLeg33([&](int l) -> const Mat3& { return data->X_PB[LegBody(l, k)].R; });
    p[k] = lanes::PerLeg3([&](int l) -> const Vec3& { return data->X_PB[LegBody(l, k)].p; });
    axis[k] =
        lanes::PerLeg3([&](int l) -> const Vec3& { return model.joint_axis[LegJoint(l, k)]; });
    const Spatial6L vb = {
        lanes::PerLeg3([&](int l) -> const Vec3& { return data->v_body[LegBody(l, k)].lin; }),
        lanes::PerLeg3([&](int l) -> const Vec3& { return data->v_body[LegBody(l, k)].ang; })};
    const Vec3L w_qd = axis[k] * lanes::PerLeg([&](int l) { return data->v[6 + LegJoint(l, k)]; });
    // X_PB^-1 a = (R^T (a_lin - p x a_ang), R^T a_ang); v_b x (0, w_qd) = (v x w_qd, w x w_qd).
    Spatial6L ab = {lanes::TransposeTimes(R[k], a_parent.lin - lanes::Cross(p[k], a_parent.ang)) +
                        lanes::Cross(vb.lin, w_qd),
                    lanes::TransposeTimes(R[k], a_parent.ang) + lanes::Cross(vb.ang, w_qd) +
                        axis[k] * lanes::PerLeg([&](int l) { return vdot[6 + LegJoint(l, k)]; })};
    const lanes::InertiaL I =
        lanes::PerLegInertia([&](int l) -> const Inertia& { return model.inertia[LegBody(l, k)]; });
    f[k] = I * ab + lanes::CrossForce(vb, I * vb);
    a_parent = ab;
  }

  // Backward pass: tau_j = S^T f_b; the parent takes the child's force X_PB f_b =
  // (R f, R n + p x R f).
  VecV tau;
  for (int k = kJointsPerLeg - 1; k >= 0; --k) {
    const Lanes tau_k = Dot(axis[k], f[k].ang);
    const Vec3L f_lin = R[k] * f[k].lin;
    const Spatial6L f_parent = {f_lin, R[k] * f[k].ang + lanes::Cross(p[k], f_lin)};
    for (int l = 0; l < kNumLegs; ++l) tau[6 + LegJoint(l, k)] = tau_k[l];
    if (k > 0) {
      f[k - 1] += f_parent;
    } else {
      data->f_body[0] += Force{lanes::Sum(f_parent.lin), lanes::Sum(f_parent.ang)};
    }
  }
  tau.head<6>() = data->f_body[0].ToVector();
  return tau;
}

void BiasForces(const Model& model, Data* data) { data->bias = Rnea(model, data, VecV::Zero()); }

}  // namespace springbok::engine
