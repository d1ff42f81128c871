// The built-in ANYmal C against the reference URDF read by an independent library, DART: masses,
// foot positions, mass matrix and bias forces.
#include "robots/anymal_c.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <random>
#include <string>

#include "engine/crba.h"
#include "engine/kinematics.h"
#include "engine/rnea.h"
#include "tests/robots/dart_reference.h"
#include "tests/support/random_state.h"

namespace springbok::robots {
namespace {

using engine::kNumJoints;
using engine::kNv;

const std::string kUrdfPath = std::string(SPRINGBOK_TEST_DATA_DIR) + "/anymal_c.urdf";

class AnymalCTest : public ::testing::Test {
 protected:
  void SetDartState() {
    std::array<double, engine::kNq> q;
    std::array<double, kNv> v;
    for (int i = 0; i < engine::kNq; ++i) q[i] = data_.q[i];
    for (int i = 0; i < kNv; ++i) v[i] = data_.v[i];
    dart_.SetState(q, v);
  }

  engine::Model model_ = AnymalC();
  engine::Data data_{model_};
  testing::DartReference dart_{kUrdfPath};
};

// Check 6a: total mass 52.1 kg within 0.05 kg, and equal to DART's sum over the URDF links.
TEST_F(AnymalCTest, TotalMassMatchesReference) {
  EXPECT_NEAR(model_.TotalMass(), 52.1, 0.05);
  EXPECT_NEAR(model_.TotalMass(), dart_.TotalMass(), 1e-9);
  EXPECT_EQ(dart_.NumDofs(), kNv);
  for (int j = 0; j < kNumJoints; ++j)
    EXPECT_EQ(model_.joint_names[j], testing::AnymalJointNames()[j]);
}

// Check 6b: foot sphere centres in the standing pose within 1 mm of DART's (in fact to 1e-9).
TEST_F(AnymalCTest, StandingFootPositionsMatchReference) {
  data_.q = engine::NeutralConfiguration();
  data_.q.tail<kNumJoints>() = AnymalCStandingPose();
  data_.v.setZero();
  engine::ForwardKinematics(model_, &data_);
  SetDartState();
  const std::array<const char*, 4> feet = {"LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"};
  for (int l = 0; l < engine::kNumLegs; ++l) {
    // The foot sphere sits 0.0225 m above the FOOT link's origin in the URDF.
    const std::array<double, 3> p = dart_.PointPosition(feet[l], {0.0, 0.0, 0.0225});
    const engine::Vec3 p_dart(p[0], p[1], p[2]);
    EXPECT_LT((data_.p_WF[l] - p_dart).norm(), 1e-3) << feet[l];
    EXPECT_LT((data_.p_WF[l] - p_dart).norm(), 1e-9) << feet[l];
  }
  // Sanity of the pose itself: feet below the hips, front feet ahead of the hind feet.
  EXPECT_LT(data_.p_WF[0].z(), -0.4);
  EXPECT_GT(data_.p_WF[0].x(), data_.p_WF[2].x());
}

// Check 7: mass matrix and bias forces for 50 random states match DART's to 1e-8 relative.
TEST_F(AnymalCTest, MassMatrixAndBiasMatchDart) {
  std::mt19937_64 rng(2024);
  double worst_M = 0.0, worst_b = 0.0;
  for (int trial = 0; trial < 50; ++trial) {
    data_.q = testing::RandomConfiguration(model_, &rng);
    data_.v = testing::RandomVelocity(&rng);
    engine::ForwardKinematics(model_, &data_);
    engine::MassMatrix(model_, &data_);
    engine::BiasForces(model_, &data_);
    SetDartState();
    const std::vector<double> M_dart = dart_.MassMatrix();
    const std::vector<double> b_dart = dart_.BiasForces();
    const engine::MatV M =
        Eigen::Map<const Eigen::Matrix<double, kNv, kNv, Eigen::RowMajor>>(M_dart.data());
    const engine::VecV b = Eigen::Map<const engine::VecV>(b_dart.data());
    worst_M = std::max(worst_M, (data_.M - M).norm() / M.norm());
    worst_b = std::max(worst_b, (data_.bias - b).norm() / b.norm());
    EXPECT_LT((data_.M - M).norm(), 1e-8 * M.norm()) << "trial " << trial;
    EXPECT_LT((data_.bias - b).norm(), 1e-8 * b.norm()) << "trial " << trial;
    // The kinetic energy confirms the velocity mapping independently of M.
    const double energy = dart_.KineticEnergy();
    EXPECT_NEAR(0.5 * data_.v.dot(data_.M * data_.v), energy, 1e-9 * energy);
  }
  std::printf("vs DART over 50 states: worst relative error %.2g (M), %.2g (bias)\n", worst_M,
              worst_b);
}

TEST(AnymalCModelTest, LimitsAndGainsFromDescription) {
  const engine::Model model = AnymalC();
  EXPECT_DOUBLE_EQ(model.torque_limit.maxCoeff(), 80.0);
  EXPECT_DOUBLE_EQ(model.velocity_limit.minCoeff(), 7.5);
  EXPECT_DOUBLE_EQ(model.foot_radius, 0.03);
  EXPECT_DOUBLE_EQ(model.q_lower[0], -0.72);  // LF_HAA
  EXPECT_DOUBLE_EQ(model.q_upper[3], 0.72);   // RF_HAA
  EXPECT_DOUBLE_EQ(model.actuator.kp[0], 80.0);
  EXPECT_DOUBLE_EQ(model.actuator.kd[0], 2.0);
}

TEST(AnymalCModelTest, ValidateRejectsBrokenModels) {
  engine::Model model = AnymalC();
  model.inertia[3].mass = -1.0;
  EXPECT_THROW(engine::Validate(model), std::invalid_argument);
  model = AnymalC();
  model.joint_axis[4] = engine::Vec3(0.0, 2.0, 0.0);
  EXPECT_THROW(engine::Validate(model), std::invalid_argument);
  model = AnymalC();
  model.inertia[0].I_o.setZero();
  EXPECT_THROW(engine::Validate(model), std::invalid_argument);
}

}  // namespace
}  // namespace springbok::robots
