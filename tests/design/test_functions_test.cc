// The built-in test functions reach their documented optima, and nothing in the box beats them.
#include "design/test_functions.h"

#include <LBFGSB.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

namespace springbok::design {
namespace {

TEST(TestFunctionsTest, OptimaAreAttainedAndNotBeatenByRandomSearch) {
  for (const std::string& name : TestFunctionNames()) {
    const TestFunction t = MakeTestFunction(name, 3);
    ASSERT_EQ(t.x_star.size(), t.dim()) << name;
    EXPECT_NEAR(t.f(t.x_star), t.f_star, 1e-5) << name;
    if (t.constraint) {
      EXPECT_GE(t.constraint(t.x_star), -1e-9) << name;
    }
    std::mt19937_64 rng(1);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    for (int k = 0; k < 200000; ++k) {
      Eigen::VectorXd x(t.dim());
      for (int j = 0; j < t.dim(); ++j) x[j] = t.lower[j] + unit(rng) * (t.upper[j] - t.lower[j]);
      if (t.constraint && t.constraint(x) < 0.0) continue;
      ASSERT_GE(t.f(x), t.f_star - 1e-6) << name;
    }
  }
}

TEST(TestFunctionsTest, BraninDiskOptimumIsTheMinimumOnItsBoundary) {
  // The unconstrained minima are infeasible, so the constrained one lies on the circle; a dense
  // scan of the circle and of the interior must not beat the documented value.
  const TestFunction t = BraninDisk();
  for (const Eigen::Vector2d& m :
       {Eigen::Vector2d(-std::numbers::pi, 12.275), Eigen::Vector2d(std::numbers::pi, 2.275),
        Eigen::Vector2d(9.42478, 2.475)}) {
    EXPECT_LT(t.constraint(m), 0.0);
  }
  double best = 1e300;
  for (int k = 0; k < 1000000; ++k) {
    const double a = 2.0 * std::numbers::pi * k / 1000000.0;
    best = std::min(best, t.f(Eigen::Vector2d(2.5 + 4.0 * std::cos(a), 7.5 + 4.0 * std::sin(a))));
  }
  EXPECT_NEAR(best, t.f_star, 1e-9);
  EXPECT_NEAR(t.constraint(t.x_star), 0.0, 1e-9);
}

TEST(TestFunctionsTest, Hartmann6HasTheLocalMinimumTheChecksReferTo) {
  // Bounded L-BFGS with central-difference gradients from random starts finds both the global
  // minimum and a local one of value kHartmann6LocalMin.
  const TestFunction t = Hartmann6();
  auto objective = [&](const Eigen::VectorXd& x, Eigen::VectorXd& grad) {
    for (int j = 0; j < 6; ++j) {
      Eigen::VectorXd xp = x, xm = x;
      xp[j] += 1e-7, xm[j] -= 1e-7;
      grad[j] = (t.f(xp) - t.f(xm)) / 2e-7;
    }
    return t.f(x);
  };
  LBFGSpp::LBFGSBParam<double> param;
  param.max_iterations = 200;
  LBFGSpp::LBFGSBSolver<double> solver(param);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  bool found_global = false, found_local = false;
  for (int start = 0; start < 100; ++start) {
    Eigen::VectorXd x = Eigen::VectorXd::NullaryExpr(6, [&] { return unit(rng); });
    double f = 0.0;
    try {
      solver.minimize(objective, x, f, t.lower, t.upper);
    } catch (const std::exception&) {
      continue;
    }
    found_global |= std::abs(f - t.f_star) < 1e-5;
    found_local |= std::abs(f - kHartmann6LocalMin) < 1e-4;
  }
  EXPECT_TRUE(found_global);
  EXPECT_TRUE(found_local);
}

TEST(TestFunctionsTest, UnknownNameIsAnError) {
  try {
    MakeTestFunction("bananas");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("bananas"), std::string::npos);
  }
}

}  // namespace
}  // namespace springbok::design
