#include "engine/aba.h"

#include <array>

#include "engine/cholesky6.h"
#include "engine/leg_lanes.h"

namespace springbok::engine {
namespace {

using lanes::Lanes;
using lanes::Mat3L;
using lanes::Spatial6L;
using lanes::Sym3L;
using lanes::Vec3L;

// A symmetric 6x6 articulated inertia per leg, [[A, B], [B^T, C]] (linear rows first), with A
// and C symmetric: 21 lanes instead of 36.
struct ArticulatedL {
  Sym3L A;
  Mat3L B;
  Sym3L C;

  Spatial6L operator*(const Spatial6L& s) const {
    return {A * s.lin + B * s.ang, lanes::TransposeTimes(B, s.lin) + C * s.ang};
  }
  // *this += other.
  void Add(const ArticulatedL& o) {
    A = {A.xx + o.A.xx, A.yy + o.A.yy, A.zz + o.A.zz, A.xy + o.A.xy, A.xz + o.A.xz, A.yz + o.A.yz};
    C = {C.xx + o.C.xx, C.yy + o.C.yy, C.zz + o.C.zz, C.xy + o.C.xy, C.xz + o.C.xz, C.yz + o.C.yz};
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) B.m[r][c] += o.B.m[r][c];
    }
  }
  // *this -= U W^T (W = U / D: the rank-one update stays symmetric).
  void SubtractOuter(const Spatial6L& U, const Spatial6L& W) {
    const Vec3L& u = U.lin;
    const Vec3L& w = W.lin;
    A = {A.xx - u.x * w.x, A.yy - u.y * w.y, A.zz - u.z * w.z,
         A.xy - u.x * w.y, A.xz - u.x * w.z, A.yz - u.y * w.z};
    const Vec3L& ua = U.ang;
    const Vec3L& wa = W.ang;
    C = {C.xx - ua.x * wa.x, C.yy - ua.y * wa.y, C.zz - ua.z * wa.z,
         C.xy - ua.x * wa.y, C.xz - ua.x * wa.z, C.yz - ua.y * wa.z};
    const Lanes ul[3] = {u.x, u.y, u.z};
    const Lanes wl[3] = {wa.x, wa.y, wa.z};
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) B.m[r][c] -= ul[r] * wl[c];
    }
  }
};

// A rigid inertia as an articulated one, [[m 1, -[h]x], [[h]x, I_o]].
// (Filled in place: returning the 672-byte struct cost a memcpy per level.)
void SetRigid(const lanes::InertiaL& I, ArticulatedL* out_ptr) {
  const Lanes zero = lanes::Broadcast(0.0);
  const Vec3L& h = I.h;
  ArticulatedL& out = *out_ptr;
  out.A = {I.mass, I.mass, I.mass, zero, zero, zero};
  out.B.m[0][0] = zero;
  out.B.m[0][1] = h.z;
  out.B.m[0][2] = -h.y;
  out.B.m[1][0] = -h.z;
  out.B.m[1][1] = zero;
  out.B.m[1][2] = h.x;
  out.B.m[2][0] = h.y;
  out.B.m[2][1] = -h.x;
  out.B.m[2][2] = zero;
  out.C = I.I_o;
}

}  // namespace

// ABA in world coordinates (Featherstone 2008, sec. 7.3 "ABA in base coordinates"; Pinocchio
// does the same). Every spatial quantity is expressed in W about W's origin, so articulated
// inertias pass from child to parent by plain addition instead of a 6x6 congruence per body: the
// only frame changes are one rigid inertia per body into W and the base's in and out. The four
// legs' passes run in lockstep, one SIMD lane per leg (engine/leg_lanes.h), with the articulated
// inertias stored by their 21 independent entries; only the base's work is scalar. BM_Aba went
// from 1.51 us per call (scalar, 6x6 Eigen products per body) to 0.46 us (CPU-time medians of
// one run on the benchmark machine).
const VecV& Aba(const Model& model, Data* data, const VecV& tau, const VecJ& armature) {
  using lanes::PerLeg;
  using lanes::PerLeg3;
  // Body and joint of level k (0 HAA, 1 HFE, 2 KFE) of leg l.
  const Transform& X_W0 = data->X_WB[0];
  const Motion v0 = X_W0.Act(data->v_body[0]);

  // Per level of the legs, one lane per leg: joint motion subspaces S in W, velocity-product
  // accelerations c, articulated inertias I^A and bias forces p^A, and the pass-2 terms.
  std::array<Spatial6L, kJointsPerLeg> S, c, pA, U;
  std::array<ArticulatedL, kJointsPerLeg> IA;
  std::array<Lanes, kJointsPerLeg> D_inv, u;

  // Pass 1, root to leaves: world velocities v_b = v_parent + S_b qd_b, c_b = v_b x S_b qd_b,
  // rigid inertias I_b in W and bias forces p_b = v_b x* I_b v_b.
  Spatial6L v_parent = lanes::Broadcast(v0.lin, v0.ang);
  for (int k = 0; k < kJointsPerLeg; ++k) {
    const Mat3L R =
        lanes::PerLeg33([&](int l) -> const Mat3& { return data->X_WB[LegBody(l, k)].R; });
    const Vec3L p = PerLeg3([&](int l) -> const Vec3& { return data->X_WB[LegBody(l, k)].p; });
    const Vec3L axis_W =
        R * PerLeg3([&](int l) -> const Vec3& { return model.joint_axis[LegJoint(l, k)]; });
    S[k] = {Cross(p, axis_W), axis_W};  // rotation about axis_W through the joint origin
    const Spatial6L s_qd = S[k] * PerLeg([&](int l) { return data->v[6 + LegJoint(l, k)]; });
    const Spatial6L v = v_parent + s_qd;
    c[k] = lanes::CrossMotion(v, s_qd);
    const lanes::InertiaL I_W = lanes::Act(R, p, lanes::PerLegInertia([&](int l) -> const Inertia& {
                                             return model.inertia[LegBody(l, k)];
                                           }));
    SetRigid(I_W, &IA[k]);
    pA[k] = lanes::CrossForce(v, I_W * v);
    v_parent = v;
  }

  // The base's rigid inertia and bias force, less the applied base wrench, in W.
  const Inertia I_W0 = Act(X_W0, model.inertia[0]);
  Mat6 IA0 = I_W0.Matrix();
  Vec6 p0 = (CrossStar(v0, I_W0 * v0) - X_W0.Act(Force::FromVector(tau.head<6>()))).ToVector();

  // Pass 2, leaves to root: U = I^A S, D = S^T U + armature, u = tau - S^T p^A; the parent
  // takes I^a = I^A - U U^T / D and p^a = p^A + I^a c + U u / D (same frame: no transform).
  for (int k = kJointsPerLeg - 1; k >= 0; --k) {
    U[k] = IA[k] * S[k];
    D_inv[k] = 1.0 / (Dot(S[k], U[k]) + PerLeg([&](int l) { return armature[LegJoint(l, k)]; }));
    u[k] = PerLeg([&](int l) { return tau[6 + LegJoint(l, k)]; }) - Dot(pA[k], S[k]);
    // With I^a c = I^A c - U (U . c) / D: p^a = p^A + I^A c + U (u - U . c) / D.
    const Spatial6L pa = pA[k] + IA[k] * c[k] + U[k] * ((u[k] - Dot(U[k], c[k])) * D_inv[k]);
    ArticulatedL& Ia = IA[k];  // I^A is not needed any more: make it I^a in place
    Ia.SubtractOuter(U[k], U[k] * D_inv[k]);
    if (k > 0) {
      IA[k - 1].Add(Ia);
      pA[k - 1] += pa;
      continue;
    }
    // The hips hang off the base: sum the four legs into its articulated inertia and bias.
    const Lanes A[3][3] = {
        {Ia.A.xx, Ia.A.xy, Ia.A.xz}, {Ia.A.xy, Ia.A.yy, Ia.A.yz}, {Ia.A.xz, Ia.A.yz, Ia.A.zz}};
    const Lanes C[3][3] = {
        {Ia.C.xx, Ia.C.xy, Ia.C.xz}, {Ia.C.xy, Ia.C.yy, Ia.C.yz}, {Ia.C.xz, Ia.C.yz, Ia.C.zz}};
    for (int r = 0; r < 3; ++r) {
      for (int col = 0; col < 3; ++col) {
        const double b = lanes::Sum(Ia.B.m[r][col]);
        IA0(r, col) += lanes::Sum(A[r][col]);
        IA0(r, 3 + col) += b;
        IA0(3 + col, r) += b;
        IA0(3 + r, 3 + col) += lanes::Sum(C[r][col]);
      }
    }
    p0.head<3>() += lanes::Sum(pa.lin);
    p0.tail<3>() += lanes::Sum(pa.ang);
  }

  // Root: a_0 = -(I^A_0)^-1 p^A_0 in the gravity-free problem.
  // (Cholesky6: BM_Aba took 0.53 us per call with Eigen's LLT<Mat6> here, 0.47 us with it.)
  const Vec6 a0 = -CholeskySolve6(Cholesky6(IA0), p0);
  data->a_body[0] = Motion::FromVector(a0);

  // Pass 3, root to leaves: a' = a_parent + c, qdd = (u - U^T a') / D, a = a' + S qdd.
  Spatial6L a_parent = lanes::Broadcast(Vec3(a0.head<3>()), Vec3(a0.tail<3>()));
  for (int k = 0; k < kJointsPerLeg; ++k) {
    const Spatial6L a_prime = a_parent + c[k];
    const Lanes qdd = (u[k] - Dot(U[k], a_prime)) * D_inv[k];
    const Spatial6L a = a_prime + S[k] * qdd;
    for (int l = 0; l < kNumLegs; ++l) {
      data->a_body[LegBody(l, k)] = {lanes::Lane(a.lin, l), lanes::Lane(a.ang, l)};
      data->vdot[6 + LegJoint(l, k)] = qdd[l];
    }
    a_parent = a;
  }

  // The base's spatial acceleration in W is X_WB vdot_B (v_B x v_B = 0), so vdot_B = X_WB^-1 a_0.
  // Gravity is a uniform acceleration field: it adds (R_WB^T g, 0) to the base's acceleration and
  // nothing to the joints (Featherstone sec. 5.3).
  data->vdot.head<6>() = X_W0.ActInv(data->a_body[0]).ToVector();
  data->vdot.head<3>() += X_W0.R.transpose() * model.options.gravity;
  return data->vdot;
}

}  // namespace springbok::engine
