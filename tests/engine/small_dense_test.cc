// The small fixed-storage factorisations against Eigen's dense ones on the same matrices.
#include "engine/small_dense.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <random>

namespace springbok::engine {
namespace {

constexpr int kCapacity = 11;
using Dense = Eigen::MatrixXd;

template <typename Factor>
void Load(const Dense& M, Factor* f) {
  f->n = static_cast<int>(M.rows());
  for (int r = 0; r < f->n; ++r) {
    for (int c = 0; c < f->n; ++c) f->A[r][c] = M(r, c);
  }
}

std::array<double, kCapacity> ToArray(const Eigen::VectorXd& v) {
  std::array<double, kCapacity> a;
  a.fill(-7.0);  // entries past n must not matter
  for (int k = 0; k < v.size(); ++k) a[k] = v[k];
  return a;
}

double RelativeError(const std::array<double, kCapacity>& x, const Eigen::VectorXd& expected) {
  double err = 0.0;
  for (int k = 0; k < expected.size(); ++k) err = std::max(err, std::abs(x[k] - expected[k]));
  return err / expected.cwiseAbs().maxCoeff();
}

// Random matrices of every size up to the capacity whose rows are scaled and shuffled so that
// partial pivoting has to interchange rows at most steps (a row-interchange bug shows up as a
// wrong solution, not as a failure), each solved for three right-hand sides with one factoring.
TEST(SmallDenseTest, LuSolvesMatchEigenPartialPivLu) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal;
  int interchanged = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 1 + trial % kCapacity;
    Dense M(n, n);
    for (int r = 0; r < n; ++r) {
      const double row_scale = std::pow(10.0, normal(rng));
      for (int c = 0; c < n; ++c) M(r, c) = row_scale * normal(rng);
    }
    SmallLu<kCapacity> lu;
    Load(M, &lu);
    ASSERT_TRUE(lu.Factor()) << "trial " << trial;
    const Eigen::PartialPivLU<Dense> reference(M);
    for (int k = 0; k < n; ++k) interchanged += reference.permutationP().indices()[k] != k;
    for (int rhs = 0; rhs < 3; ++rhs) {
      const Eigen::VectorXd b = Eigen::VectorXd::NullaryExpr(n, [&] { return normal(rng); });
      const Eigen::VectorXd expected = reference.solve(b);
      std::array<double, kCapacity> x = ToArray(b);
      ASSERT_TRUE(lu.Solve(&x));
      // Both are backward stable: the solutions agree to the condition number times rounding.
      const double cond = M.norm() * M.inverse().norm();
      EXPECT_LT(RelativeError(x, expected), 1e-14 * cond + 1e-13) << "trial " << trial;
      // And x solves the system.
      Eigen::VectorXd xv(n);
      for (int k = 0; k < n; ++k) xv[k] = x[k];
      EXPECT_LT((M * xv - b).cwiseAbs().maxCoeff(),
                1e-12 * M.cwiseAbs().maxCoeff() * xv.norm() + 1e-13)
          << "trial " << trial;
    }
  }
  EXPECT_GT(interchanged, 500);  // the pivoting was exercised
}

TEST(SmallDenseTest, LuRefusesSingularAndNanMatrices) {
  SmallLu<kCapacity> lu;
  Dense M(3, 3);
  M << 1, 2, 3, 2, 4, 6, 1, 0, 1;  // rank 2: rows 0 and 1 are parallel
  Load(M, &lu);
  EXPECT_FALSE(lu.Factor());
  M << 1, 2, 3, 0, std::nan(""), 1, 1, 0, 1;
  Load(M, &lu);
  EXPECT_FALSE(lu.Factor());
  // A zero leading entry needs an interchange, not a refusal.
  M << 0, 1, 0, 1, 0, 0, 0, 0, 2;
  Load(M, &lu);
  ASSERT_TRUE(lu.Factor());
  std::array<double, kCapacity> x{3.0, 5.0, 8.0};
  ASSERT_TRUE(lu.Solve(&x));
  EXPECT_EQ(x[0], 5.0);
  EXPECT_EQ(x[1], 3.0);
  EXPECT_EQ(x[2], 4.0);
}

TEST(SmallDenseTest, CholeskySolvesMatchEigenLltAndRefusesIndefinite) {
  std::mt19937_64 rng(12);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 1 + trial % kCapacity;
    const Dense B = Dense::NullaryExpr(n, n, [&] { return normal(rng); });
    const Dense M = B * B.transpose() + 1e-3 * Dense::Identity(n, n);
    SmallCholesky<kCapacity> chol;
    Load(M, &chol);
    ASSERT_TRUE(chol.Factor()) << "trial " << trial;
    const Eigen::LLT<Dense> reference(M);
    const Eigen::VectorXd b = Eigen::VectorXd::NullaryExpr(n, [&] { return normal(rng); });
    const Eigen::VectorXd expected = reference.solve(b);
    std::array<double, kCapacity> x = ToArray(b);
    chol.Solve(&x);
    const double cond = M.norm() * M.inverse().norm();
    EXPECT_LT(RelativeError(x, expected), 1e-14 * cond + 1e-13) << "trial " << trial;
  }
  SmallCholesky<kCapacity> chol;
  Dense M(2, 2);
  M << 1, 2, 2, 1;  // eigenvalues 3 and -1
  Load(M, &chol);
  EXPECT_FALSE(chol.Factor());
}

}  // namespace
}  // namespace springbok::engine
