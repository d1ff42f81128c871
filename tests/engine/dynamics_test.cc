// RNEA, CRBA and ABA checked against each other on random states (as Pinocchio's tests do), and
// against kinetic energy summed body by body.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <random>

#include "engine/aba.h"
#include "engine/crba.h"
#include "engine/kinematics.h"
#include "engine/rnea.h"
#include "robots/anymal_c.h"
#include "tests/support/random_state.h"

namespace springbok::engine {
namespace {

class DynamicsTest : public ::testing::Test {
 protected:
  void Randomize() {
    data_.q = testing::RandomConfiguration(model_, &rng_);
    data_.v = testing::RandomVelocity(&rng_);
    ForwardKinematics(model_, &data_);
  }

  Model model_ = robots::AnymalC();
  Data data_{model_};
  std::mt19937_64 rng_{42};
};

// Check 1: ABA equals the CRBA solve M^-1 (tau - b) to 1e-10 relative on 100 random states.
TEST_F(DynamicsTest, AbaMatchesCrbaSolve) {
  for (int trial = 0; trial < 100; ++trial) {
    Randomize();
    const VecV tau = testing::RandomForce(&rng_);
    MassMatrix(model_, &data_);
    BiasForces(model_, &data_);
    const VecV expected = data_.M.llt().solve(tau - data_.bias);
    const VecV vdot = Aba(model_, &data_, tau);
    EXPECT_LT((vdot - expected).norm(), 1e-10 * expected.norm()) << "trial " << trial;
  }
}

// ABA's armature term is M + diag(0, armature), the matrix of the implicit PD step.
TEST_F(DynamicsTest, AbaArmatureMatchesAugmentedMassMatrix) {
  for (int trial = 0; trial < 20; ++trial) {
    Randomize();
    const VecV tau = testing::RandomForce(&rng_);
    VecJ armature;
    for (int j = 0; j < kNumJoints; ++j) armature[j] = 0.01 * (j + 1);
    MassMatrix(model_, &data_);
    BiasForces(model_, &data_);
    MatV H = data_.M;
    H.diagonal().tail<kNumJoints>() += armature;
    const VecV expected = H.llt().solve(tau - data_.bias);
    EXPECT_LT((Aba(model_, &data_, tau, armature) - expected).norm(), 1e-10 * expected.norm());
  }
}

// Check 2: RNEA(q, v, ABA(q, v, tau)) = tau to 1e-9.
TEST_F(DynamicsTest, RneaInvertsAba) {
  for (int trial = 0; trial < 100; ++trial) {
    Randomize();
    const VecV tau = testing::RandomForce(&rng_);
    const VecV vdot = Aba(model_, &data_, tau);
    EXPECT_LT((Rnea(model_, &data_, vdot) - tau).norm(), 1e-9) << "trial " << trial;
  }
}

// RNEA is affine in vdot with slope M: RNEA(vdot) - RNEA(0) = M vdot.
TEST_F(DynamicsTest, RneaSlopeIsMassMatrix) {
  for (int trial = 0; trial < 20; ++trial) {
    Randomize();
    const VecV vdot = testing::RandomForce(&rng_, 5.0);
    MassMatrix(model_, &data_);
    BiasForces(model_, &data_);
    const VecV expected = data_.M * vdot;
    EXPECT_LT((Rnea(model_, &data_, vdot) - data_.bias - expected).norm(), 1e-10 * expected.norm());
  }
}

// Check 3 (first half): M is symmetric positive definite, with the arrow structure.
TEST_F(DynamicsTest, MassMatrixIsSymmetricPositiveDefiniteArrow) {
  for (int trial = 0; trial < 100; ++trial) {
    Randomize();
    MassMatrix(model_, &data_);
    const MatV& M = data_.M;
    EXPECT_LT((M - M.transpose()).norm(), 1e-14 * M.norm());
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatV>(M).eigenvalues().minCoeff(), 0.0);
    for (int a = 0; a < kNumLegs; ++a) {
      for (int b = 0; b < kNumLegs; ++b) {
        if (a == b) continue;
        EXPECT_EQ((M.block<3, 3>(6 + 3 * a, 6 + 3 * b).norm()), 0.0);
      }
    }
  }
}

// 1/2 v^T M v equals the kinetic energy summed over bodies from their own velocities; the base
// rows of M v are the total momentum about the base origin.
TEST_F(DynamicsTest, MassMatrixGivesKineticEnergyAndMomentum) {
  for (int trial = 0; trial < 20; ++trial) {
    Randomize();
    MassMatrix(model_, &data_);
    double energy = 0.0;
    Force momentum_B;
    for (int b = 0; b < kNumBodies; ++b) {
      energy += model_.inertia[b].KineticEnergy(data_.v_body[b]);
      const Transform X_BB = data_.X_WB[0].Inverse() * data_.X_WB[b];
      momentum_B += X_BB.Act(model_.inertia[b] * data_.v_body[b]);
    }
    EXPECT_NEAR(0.5 * data_.v.dot(data_.M * data_.v), energy, 1e-12 * energy);
    const Vec6 h = data_.M.topRows<6>() * data_.v;
    EXPECT_LT((h - momentum_B.ToVector()).norm(), 1e-12 * h.norm());
  }
}

// Gravity alone: the bias at zero velocity is the gravity wrench, whose base force is m R^T (-g).
TEST_F(DynamicsTest, GravityBiasAtRestIsWeight) {
  Randomize();
  data_.v.setZero();
  ForwardKinematics(model_, &data_);
  BiasForces(model_, &data_);
  const Vec3 expected = -model_.TotalMass() * data_.X_WB[0].R.transpose() * model_.options.gravity;
  EXPECT_LT((data_.bias.head<3>() - expected).norm(), 1e-10 * expected.norm());
}

}  // namespace
}  // namespace springbok::engine
