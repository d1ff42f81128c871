#include "engine/aba.h"

namespace springbok::engine {

// ABA in world coordinates (Featherstone 2008, sec. 7.3 "ABA in base coordinates"; Pinocchio
// does the same). Every spatial quantity is expressed in W about W's origin, so articulated
// inertias pass from child to parent by plain addition instead of a 6x6 congruence per body: the
// only frame changes are one rigid inertia per body into W and the base's in and out.
const VecV& Aba(const Model& model, Data* data, const VecV& tau, const VecJ& armature) {
  std::array<Motion, kNumBodies> S;  // joint motion subspaces in W (S[0] unused)

  // Pass 1, root to leaves: world velocities v_b = v_parent + S_b qd_b, velocity-product
  // accelerations c_b = v_b x S_b qd_b (kept in a_body until pass 3), rigid inertias I_b in W and
  // bias forces p_b = v_b x* I_b v_b.
  std::array<Motion, kNumBodies> v;
  v[0] = data->X_WB[0].Act(data->v_body[0]);
  for (int b = 0; b < kNumBodies; ++b) {
    if (b > 0) {
      const int j = b - 1;
      const Transform& X_Wb = data->X_WB[b];
      const Vec3 axis_W = X_Wb.R * model.joint_axis[j];
      S[b] = {X_Wb.p.cross(axis_W), axis_W};  // rotation about axis_W through the joint origin
      const Motion s_qd = S[b] * data->v[6 + j];
      v[b] = v[ParentBody(b)] + s_qd;
      data->a_body[b] = Cross(v[b], s_qd);
    }
    const Inertia I_W = Act(data->X_WB[b], model.inertia[b]);
    data->I_articulated[b] = I_W.Matrix();
    data->f_body[b] = CrossStar(v[b], I_W * v[b]);
  }
  data->f_body[0] -= data->X_WB[0].Act(Force::FromVector(tau.head<6>()));

  // Pass 2, leaves to root: U = I^A S, D = S^T U + armature, u = tau - S^T p^A; the parent
  // takes I^a = I^A - U U^T / D and p^a = p^A + I^a c + U u / D (same frame: no transform).
  for (int b = kNumBodies - 1; b >= 1; --b) {
    const int j = b - 1;
    const Vec6 s = S[b].ToVector();
    const Mat6& IA = data->I_articulated[b];
    const Vec6 U = IA * s;
    const double D_inv = 1.0 / (s.dot(U) + armature[j]);
    const double u = tau[6 + j] - data->f_body[b].ToVector().dot(s);
    data->U[b] = U;
    data->D_inv[b] = D_inv;
    data->u[b] = u;
    const int parent = ParentBody(b);
    // With I^a c = I^A c - U (U . c) / D: p^a = p^A + I^A c + U (u - U . c) / D.
    const Vec6 c = data->a_body[b].ToVector();
    const Vec6 pa = data->f_body[b].ToVector() + IA * c + U * ((u - U.dot(c)) * D_inv);
    data->f_body[parent] += Force::FromVector(pa);
    Mat6& IA_parent = data->I_articulated[parent];
    IA_parent += IA;
    IA_parent.noalias() -= (U * D_inv) * U.transpose();
  }

  // Root: a_0 = -(I^A_0)^-1 p^A_0 in the gravity-free problem.
  data->a_body[0] =
      Motion::FromVector(-data->I_articulated[0].llt().solve(data->f_body[0].ToVector()));

  // Pass 3, root to leaves: a' = a_parent + c, qdd = (u - U^T a') / D, a = a' + S qdd.
  for (int b = 1; b < kNumBodies; ++b) {
    const int j = b - 1;
    const Motion a_prime = data->a_body[ParentBody(b)] + data->a_body[b];
    const double qdd = (data->u[b] - data->U[b].dot(a_prime.ToVector())) * data->D_inv[b];
    data->a_body[b] = a_prime + S[b] * qdd;
    data->vdot[6 + j] = qdd;
  }

  // The base's spatial acceleration in W is X_WB vdot_B (v_B x v_B = 0), so vdot_B = X_WB^-1 a_0.
  // Gravity is a uniform acceleration field: it adds (R_WB^T g, 0) to the base's acceleration and
  // nothing to the joints (Featherstone sec. 5.3).
  data->vdot.head<6>() = data->X_WB[0].ActInv(data->a_body[0]).ToVector();
  data->vdot.head<3>() += data->X_WB[0].R.transpose() * model.options.gravity;
  return data->vdot;
}

}  // namespace springbok::engine
