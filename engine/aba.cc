#include "engine/aba.h"

namespace springbok::engine {
namespace {

// [p]x M, column by column.
Mat3 CrossColumns(const Vec3& p, const Mat3& M) {
  Mat3 out;
  for (int k = 0; k < 3; ++k) out.col(k) = p.cross(M.col(k));
  return out;
}

// Spatial inertia I_B (6x6, linear-angular blocks [[A, B], [B^T, C]]) expressed in the parent P
// given X_PB: I_P = T^T I_B T with T = X_PB^-1 (motion P -> B). With A' = R A R^T, B' = R B R^T,
// C' = R C R^T and P = [p]x this is [[A', B' - A'P], [., C' - P A' P + P B' - B'^T P]]; since A'
// is symmetric, A'P = -(P A')^T and B'^T P = -(P B')^T.
Mat6 InertiaToParent(const Transform& X_PB, const Mat6& I_B) {
  const Mat3& R = X_PB.R;
  const Vec3& p = X_PB.p;
  const Mat3 A = R * I_B.topLeftCorner<3, 3>() * R.transpose();
  const Mat3 B = R * I_B.topRightCorner<3, 3>() * R.transpose();
  const Mat3 C = R * I_B.bottomRightCorner<3, 3>() * R.transpose();
  const Mat3 AP = -CrossColumns(p, A).transpose();
  const Mat3 PB = CrossColumns(p, B);
  const Mat3 top_right = B - AP;
  Mat6 I_P;
  I_P.topLeftCorner<3, 3>() = A;
  I_P.topRightCorner<3, 3>() = top_right;
  I_P.bottomLeftCorner<3, 3>() = top_right.transpose();
  I_P.bottomRightCorner<3, 3>() = C - CrossColumns(p, AP) + PB + PB.transpose();
  return I_P;
}

Vec6 MotionVec(const Motion& m) { return m.ToVector(); }

}  // namespace

const VecV& Aba(const Model& model, Data* data, const VecV& tau, const VecJ& armature) {
  // Pass 1: rigid-body inertias and bias forces p_b = v_b x* I_b v_b; the velocity-product
  // accelerations c_b = v_b x S_b qd_b are kept in a_body until pass 3.
  for (int b = 0; b < kNumBodies; ++b) {
    const Inertia& I = model.inertia[b];
    const Motion& vb = data->v_body[b];
    data->I_articulated[b] = I.Matrix();
    data->f_body[b] = CrossStar(vb, I * vb);
    if (b > 0) {
      data->a_body[b] = Cross(vb, Motion{Vec3::Zero(), model.joint_axis[b - 1] * data->v[5 + b]});
    }
  }
  data->f_body[0] -= Force::FromVector(tau.head<6>());

  // Pass 2, leaves to root: U = I^A S, D = S^T U + armature, u = tau - S^T p^A;
  // the parent takes I^a = I^A - U U^T / D and p^a = p^A + I^a c + U u / D.
  for (int b = kNumBodies - 1; b >= 1; --b) {
    const int j = b - 1;
    const Vec3& axis = model.joint_axis[j];
    const Mat6& IA = data->I_articulated[b];
    const Vec6 U = IA.rightCols<3>() * axis;
    const double D = axis.dot(U.tail<3>()) + armature[j];
    const double u = tau[6 + j] - axis.dot(data->f_body[b].ang);
    data->U[b] = U;
    data->D_inv[b] = 1.0 / D;
    data->u[b] = u;
    const Mat6 Ia = IA - U * U.transpose() * data->D_inv[b];
    const Vec6 pa = data->f_body[b].ToVector() + Ia * MotionVec(data->a_body[b]) +
                    U * (u * data->D_inv[b]);
    const int parent = ParentBody(b);
    data->I_articulated[parent] += InertiaToParent(data->X_PB[b], Ia);
    data->f_body[parent] += data->X_PB[b].Act(Force::FromVector(pa));
  }

  // Root: a_0 = -(I^A_0)^-1 p^A_0 in the gravity-free problem.
  data->a_body[0] =
      Motion::FromVector(-data->I_articulated[0].llt().solve(data->f_body[0].ToVector()));
  data->vdot.head<6>() = data->a_body[0].ToVector();

  // Pass 3, root to leaves: a' = X^-1 a_parent + c, qdd = (u - U^T a') / D, a = a' + S qdd.
  for (int b = 1; b < kNumBodies; ++b) {
    const int j = b - 1;
    Motion a = data->X_PB[b].ActInv(data->a_body[ParentBody(b)]) + data->a_body[b];
    const double qdd = (data->u[b] - data->U[b].dot(a.ToVector())) * data->D_inv[b];
    a.ang += model.joint_axis[j] * qdd;
    data->a_body[b] = a;
    data->vdot[6 + j] = qdd;
  }

  // Gravity is a uniform acceleration field: it adds (R_WB^T g, 0) to the base's spatial
  // acceleration and nothing to the joints (Featherstone sec. 5.3).
  data->vdot.head<3>() += data->X_WB[0].R.transpose() * model.options.gravity;
  return data->vdot;
}

}  // namespace springbok::engine
