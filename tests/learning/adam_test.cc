#include "learning/nn/adam.h"

#include <gtest/gtest.h>

#include <cmath>

namespace springbok::nn {
namespace {

// Two steps of Algorithm 1 of Kingma & Ba written out in double.
TEST(AdamTest, TwoStepsMatchAlgorithmInDouble) {
  const AdamConfig c;
  Vector theta(3), g1(3), g2(3);
  theta << 1.0f, -2.0f, 0.5f;
  g1 << 0.1f, -0.3f, 2.0f;
  g2 << -0.2f, 0.1f, 1.0f;
  AdamState s;
  s.Reset(3);
  const float lr = 1e-2f;
  Vector t = theta;
  AdamStep(c, lr, g1, &s, &t);
  AdamStep(c, lr, g2, &s, &t);
  EXPECT_EQ(s.step, 2);
  for (int i = 0; i < 3; ++i) {
    double m = 0, v = 0, x = theta[i];
    const double g[2] = {g1[i], g2[i]};
    for (int k = 1; k <= 2; ++k) {
      m = 0.9 * m + 0.1 * g[k - 1];
      v = 0.999 * v + 0.001 * g[k - 1] * g[k - 1];
      const double m_hat = m / (1 - std::pow(0.9, k)), v_hat = v / (1 - std::pow(0.999, k));
      x -= lr * m_hat / (std::sqrt(v_hat) + 1e-8);
    }
    // float32 state: a few ulps (relative 1e-6) of the double recursion.
    EXPECT_NEAR(t[i], x, 1e-6 * std::abs(x)) << i;
    EXPECT_NEAR(s.m[i], m, 1e-6 * std::abs(m)) << i;
    EXPECT_NEAR(s.v[i], v, 1e-6 * v) << i;
  }
  // The first step moves every parameter by lr against its gradient's sign.
  AdamState fresh;
  fresh.Reset(3);
  Vector u = theta;
  AdamStep(c, lr, g1, &fresh, &u);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(u[i] - theta[i], -lr * (g1[i] > 0 ? 1 : -1), 1e-6);
}

TEST(AdamTest, ClipGradNormScalesToMaxNormAndReportsNorm) {
  Vector g(4);
  g << 3.0f, 4.0f, 0.0f, 12.0f;  // norm 13
  const double norm = ClipGradNorm(1.0f, &g);
  EXPECT_NEAR(norm, 13.0, 1e-6);
  EXPECT_NEAR(g.norm(), 1.0, 1e-6);
  EXPECT_NEAR(g[3] / g[0], 4.0, 1e-6);
  Vector small(2);
  small << 0.3f, 0.4f;
  EXPECT_NEAR(ClipGradNorm(1.0f, &small), 0.5, 1e-7);
  EXPECT_EQ(small[0], 0.3f);  // below the limit: untouched
}

}  // namespace
}  // namespace springbok::nn
