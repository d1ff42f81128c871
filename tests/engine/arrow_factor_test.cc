// The arrow-structured factorisation against a dense Cholesky of the same matrix.
#include "engine/arrow_factor.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "engine/crba.h"
#include "engine/kinematics.h"
#include "robots/anymal_c.h"
#include "tests/support/random_state.h"

namespace springbok::engine {
namespace {

// Check 3 (second half): structured solves match a dense Cholesky to 1e-12 relative, with and
// without the implicit-PD joint diagonal.
TEST(ArrowFactorTest, SolvesMatchDenseCholesky) {
  const Model model = robots::AnymalC();
  Data data(model);
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 100; ++trial) {
    data.q = testing::RandomConfiguration(model, &rng);
    ForwardKinematics(model, &data);
    MassMatrix(model, &data);
    const VecJ diag = trial % 2 == 0 ? VecJ::Zero() : VecJ(VecJ::Constant(0.01 + 1e-3 * trial));
    MatV H = data.M;
    H.diagonal().tail<kNumJoints>() += diag;
    ArrowFactor factor;
    ASSERT_TRUE(FactorMassMatrix(data.M, diag, &factor));
    const VecV r = testing::RandomForce(&rng);
    const VecV expected = H.llt().solve(r);
    EXPECT_LT((SolveMassMatrix(factor, r) - expected).norm(), 1e-12 * expected.norm())
        << "trial " << trial;
    // Multi-column solve: H X = I gives the inverse.
    const MatV inverse = SolveMassMatrix<kNv>(factor, MatV::Identity());
    EXPECT_LT((H * inverse - MatV::Identity()).norm(), 1e-10);
  }
}

TEST(ArrowFactorTest, RejectsIndefiniteMatrix) {
  MatV M = MatV::Identity();
  M(6, 6) = -1.0;
  ArrowFactor factor;
  EXPECT_FALSE(FactorMassMatrix(M, VecJ::Zero(), &factor));
  MatV N = MatV::Identity();
  N(0, 0) = -1.0;
  EXPECT_FALSE(FactorMassMatrix(N, VecJ::Zero(), &factor));
}

}  // namespace
}  // namespace springbok::engine
