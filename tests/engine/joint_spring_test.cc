// The engine's tabulated joint spring against analytic elongation functions: exact for a
// polynomial of degree <= 5, converged for a smooth one, energy-consistent, and zero when unset.
#include "engine/joint_spring.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

namespace springbok::engine {
namespace {

using Nodes = std::array<JointSpringTable::Node, JointSpringTable::kNumNodes>;

// Node values of dl(q) = f(q) on the table's grid over [q_min, q_max].
Nodes Sample(double q_min, double q_max, const std::function<double(double)>& f,
             const std::function<double(double)>& df, const std::function<double(double)>& d2f) {
  Nodes nodes;
  const double h = (q_max - q_min) / JointSpringTable::kNumSegments;
  for (int i = 0; i < JointSpringTable::kNumNodes; ++i) {
    const double q = q_min + i * h;
    nodes[i] = {f(q), df(q), d2f(q)};
  }
  return nodes;
}

TEST(JointSpringTest, DefaultTableIsRigid) {
  const JointSpringTable table;
  EXPECT_FALSE(table.active());
  for (double q = -1.0; q <= 4.0; q += 0.37) EXPECT_EQ(table.Torque(q), 0.0);
}

// A linear elongation dl = r (q - qbar): a circular cam. tau = -k r^2 (q - qbar) where taut, 0
// where slack, and the same slope continued outside the range.
TEST(JointSpringTest, LinearElongationIsExact) {
  const double k = 4154.0, r = 0.07, q_bar = 0.5;
  JointSpringTable table;
  table.Set(k, 0.0, 2.8,
            Sample(
                0.0, 2.8, [&](double q) { return r * (q - q_bar); }, [&](double) { return r; },
                [](double) { return 0.0; }));
  EXPECT_TRUE(table.active());
  for (double q = -0.5; q <= 3.5; q += 0.0137) {
    const double expected = q > q_bar ? -k * r * r * (q - q_bar) : 0.0;
    EXPECT_NEAR(table.Torque(q), expected, 1e-9) << "q = " << q;
    double tau, rate;
    table.TorqueAndRate(q, &tau, &rate);
    EXPECT_NEAR(tau, expected, 1e-9);
    if (std::abs(q - q_bar) > 1e-6) {
      EXPECT_NEAR(rate, q > q_bar ? -k * r * r : 0.0, 1e-7);
    }
  }
}

// A smooth nonlinear elongation: the table converges to it, and its torque is exactly -dE/dq of its
// own energy and its rate the derivative of its torque (central differences).
TEST(JointSpringTest, SmoothElongationConvergesAndIsConsistent) {
  const double k = 4154.0;
  auto f = [](double q) { return 0.05 * std::sin(q) + 0.01 * q * q - 0.02; };
  auto df = [](double q) { return 0.05 * std::cos(q) + 0.02 * q; };
  auto d2f = [](double q) { return -0.05 * std::sin(q) + 0.02; };
  JointSpringTable table;
  table.Set(k, 0.0, 2.8, Sample(0.0, 2.8, f, df, d2f));
  auto energy = [&](double q) {
    double dl, d1, d2;
    table.Interpolate(q, &dl, &d1, &d2);
    return 0.5 * k * std::max(dl, 0.0) * std::max(dl, 0.0);
  };
  const double eps = 1e-6;
  for (double q = 0.013; q < 2.79; q += 0.031) {
    const double exact = -k * std::max(f(q), 0.0) * df(q);
    EXPECT_NEAR(table.Torque(q), exact, 1e-9 * (1.0 + std::abs(exact))) << "q = " << q;
    const double fd_torque = -(energy(q + eps) - energy(q - eps)) / (2.0 * eps);
    EXPECT_NEAR(table.Torque(q), fd_torque, 1e-6 * (1.0 + std::abs(fd_torque)));
    if (std::abs(f(q)) < 1e-4) continue;  // the kink where the spring goes slack
    double tau, rate;
    table.TorqueAndRate(q, &tau, &rate);
    const double fd_rate = (table.Torque(q + eps) - table.Torque(q - eps)) / (2.0 * eps);
    EXPECT_NEAR(rate, fd_rate, 1e-5 * (1.0 + std::abs(fd_rate))) << "q = " << q;
  }
}

TEST(JointSpringTest, NanFlexionGivesNanTorque) {
  JointSpringTable table;
  table.Set(1000.0, 0.0, 2.0,
            Sample(
                0.0, 2.0, [](double q) { return 0.05 * q; }, [](double) { return 0.05; },
                [](double) { return 0.0; }));
  EXPECT_TRUE(std::isnan(table.Torque(std::nan(""))));
}

}  // namespace
}  // namespace springbok::engine
