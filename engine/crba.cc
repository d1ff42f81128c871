#include "engine/crba.h"

#include <array>

#include "engine/leg_lanes.h"

namespace springbok::engine {

// The legs run in lockstep, one lane each (engine/leg_lanes.h); only the base is scalar. Measured
// on the benchmark machine (BM_Crba, CPU-time medians of one run): 0.52 us per call with a
// scalar loop over the 12 bodies, 0.24 us in lanes.
void MassMatrix(const Model& model, Data* data) {
  using lanes::Lanes;
  using lanes::Mat3L;
  using lanes::Spatial6L;
  using lanes::Vec3L;

  // X_PB and joint axes of each level k of the legs.
  std::array<Mat3L, kJointsPerLeg> R;
  std::array<Vec3L, kJointsPerLeg> p, axis;
  for (int k = 0; k < kJointsPerLeg; ++k) {
    R[k] = lanes::PerLeg33([&](int l) -> const Mat3& { return data->X_PB[LegBody(l, k)].R; });
    p[k] = lanes::PerLeg3([&](int l) -> const Vec3& { return data->X_PB[LegBody(l, k)].p; });
    axis[k] =
        lanes::PerLeg3([&](int l) -> const Vec3& { return model.joint_axis[LegJoint(l, k)]; });
  }
  // Force X_PB f = (R f, R n + p x R f) from level k's frame into its parent's.
  auto to_parent = [&](int k, const Spatial6L& f) -> Spatial6L {
    const Vec3L lin = R[k] * f.lin;
    return {lin, R[k] * f.ang + lanes::Cross(p[k], lin)};
  };

  // Composite inertias, leaves first: I^c_parent += X_PB I^c_b X_PB^-1 (in the parent's frame).
  std::array<lanes::InertiaL, kJointsPerLeg> Ic;
  for (int k = kJointsPerLeg - 1; k >= 0; --k) {
    Ic[k] =
        lanes::PerLegInertia([&](int l) -> const Inertia& { return model.inertia[LegBody(l, k)]; });
    if (k < kJointsPerLeg - 1) Ic[k] = Ic[k] + lanes::Act(R[k + 1], p[k + 1], Ic[k + 1]);
  }
  const lanes::InertiaL hips = lanes::Act(R[0], p[0], Ic[0]);
  const Inertia& I_base = model.inertia[0];
  const Inertia base_composite{I_base.mass + lanes::Sum(hips.mass), I_base.h + lanes::Sum(hips.h),
                               I_base.I_o + lanes::Sum(hips.I_o)};

  // Every entry but those coupling two different legs is written below; those are zero from
  // Data's construction on and never written (zeroing all of M was a 2.6 KB memset per step).
  MatV& M = data->M;
  M.topLeftCorner<6, 6>() = base_composite.Matrix();
  for (int k = 0; k < kJointsPerLeg; ++k) {
    // F = I^c_b S_b = (-h x a, I_o a), then carried towards the root: M(i, j) = S_i^T F for each
    // ancestor i, and the base column is F in the base frame.
    const Vec3L& a = axis[k];
    Spatial6L F = {lanes::Cross(a, Ic[k].h), Ic[k].I_o * a};
    const Lanes m_jj = Dot(a, F.ang);
    for (int l = 0; l < kNumLegs; ++l) M(6 + LegJoint(l, k), 6 + LegJoint(l, k)) = m_jj[l];
    for (int i = k - 1; i >= 0; --i) {
      F = to_parent(i + 1, F);
      const Lanes m_ij = Dot(axis[i], F.ang);
      for (int l = 0; l < kNumLegs; ++l) {
        M(6 + LegJoint(l, i), 6 + LegJoint(l, k)) = m_ij[l];
        M(6 + LegJoint(l, k), 6 + LegJoint(l, i)) = m_ij[l];
      }
    }
    F = to_parent(0, F);  // into the base frame
    // Element by element: through a Vec6 temporary per leg the whole call took 0.33 us, not 0.26.
    const Lanes f[6] = {F.lin.x, F.lin.y, F.lin.z, F.ang.x, F.ang.y, F.ang.z};
    for (int l = 0; l < kNumLegs; ++l) {
      const int col = 6 + LegJoint(l, k);
      for (int r = 0; r < 6; ++r) {
        M(r, col) = f[r][l];
        M(col, r) = f[r][l];
      }
    }
  }
}

}  // namespace springbok::engine
