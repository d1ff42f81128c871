#include "learning/env/leg_ik.h"

#include <gtest/gtest.h>

#include <random>

#include "engine/data.h"
#include "engine/kinematics.h"
#include "robots/anymal_c.h"

namespace springbok::env {
namespace {

using engine::Vec3;

// The IK's own forward kinematics agrees with the engine's (identity base at the origin).
TEST(LegIkTest, ForwardKinematicsMatchesEngine) {
  const engine::Model model = robots::AnymalC();
  const LegGeometry g = MakeLegGeometry(model);
  engine::Data data(model);
  std::mt19937_64 gen(1);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  for (int trial = 0; trial < 50; ++trial) {
    data.q = engine::NeutralConfiguration();
    for (int j = 0; j < engine::kNumJoints; ++j) data.q[7 + j] = u(gen);
    engine::ForwardKinematics(model, &data);
    for (int l = 0; l < engine::kNumLegs; ++l) {
      const Vec3 p = LegForwardKinematics(g, l, data.q.segment<3>(7 + 3 * l));
      EXPECT_LT((p - data.p_WF[l]).norm(), 1e-12) << "leg " << l;
    }
  }
}

// IK(FK(q)) = q to 1e-9 over the reachable workspace of the standing knee branch: HAA within its
// limits, HFE over +-1.2 rad, knee flexion from 0.05 rad past straight to 2.5 rad, keeping the foot
// below the HAA axis (the branch the IK picks).
TEST(LegIkTest, InverseOfForwardKinematics) {
  const engine::Model model = robots::AnymalC();
  const LegGeometry g = MakeLegGeometry(model);
  std::mt19937_64 gen(2);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int checked = 0;
  double worst = 0.0;
  for (int trial = 0; trial < 20000; ++trial) {
    const int l = trial % engine::kNumLegs;
    const int j = 3 * l;
    // Straight-leg knee angle: alpha = 0 in the IK's law of cosines.
    const Vec3& k = g.p_thigh_kfe[l];
    const Vec3& f = g.p_shank_foot[l];
    const double straight = std::atan2(f.z(), f.x()) - std::atan2(k.z(), k.x());
    Vec3 q;
    q[0] = model.q_lower[j] + unit(gen) * (model.q_upper[j] - model.q_lower[j]);
    q[1] = -1.2 + 2.4 * unit(gen);
    q[2] = straight + g.knee_sign[l] * (0.05 + 2.45 * unit(gen));
    // Keep the foot below the HAA axis in the hip frame (z_h < 0).
    const Vec3 p = LegForwardKinematics(g, l, q);
    const Vec3 r = p - g.p_B_haa[l];
    const double c = std::cos(q[0]), s = std::sin(q[0]);
    const double z_h = -s * r.y() + c * r.z();
    if (z_h > -0.05) continue;
    Vec3 q_ik;
    ASSERT_TRUE(LegInverseKinematics(g, l, p, &q_ik)) << "leg " << l << " q " << q.transpose();
    const double err = (q_ik - q).cwiseAbs().maxCoeff();
    worst = std::max(worst, err);
    EXPECT_LT(err, 1e-9) << "leg " << l << " q " << q.transpose() << " ik " << q_ik.transpose();
    ++checked;
  }
  EXPECT_GT(checked, 10000);
  RecordProperty("worst_error", std::to_string(worst));
}

// The standing pose is in the IK's branch and round-trips.
TEST(LegIkTest, StandingPoseRoundTrips) {
  const engine::Model model = robots::AnymalC();
  const LegGeometry g = MakeLegGeometry(model);
  for (int l = 0; l < engine::kNumLegs; ++l) {
    const Vec3 q = model.q_stand.segment<3>(3 * l);
    Vec3 q_ik;
    ASSERT_TRUE(LegInverseKinematics(g, l, LegForwardKinematics(g, l, q), &q_ik));
    EXPECT_LT((q_ik - q).norm(), 1e-12) << "leg " << l;
  }
}

// A target beyond the leg's length is flagged and projected to the stretched leg.
TEST(LegIkTest, UnreachableTargetIsFlagged) {
  const engine::Model model = robots::AnymalC();
  const LegGeometry g = MakeLegGeometry(model);
  const Vec3 far = g.p_B_haa[0] + Vec3(0.0, 0.1, -2.0);
  Vec3 q;
  EXPECT_FALSE(LegInverseKinematics(g, 0, far, &q));
  EXPECT_TRUE(q.allFinite());
}

TEST(LegIkTest, RejectsOtherAxes) {
  engine::Model model = robots::AnymalC();
  model.joint_axis[1] = Vec3::UnitZ();
  EXPECT_THROW(MakeLegGeometry(model), std::invalid_argument);
}

}  // namespace
}  // namespace springbok::env
