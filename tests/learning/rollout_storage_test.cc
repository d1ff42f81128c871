#include "learning/ppo/rollout_storage.h"

#include <gtest/gtest.h>

#include <cmath>

namespace springbok::ppo {
namespace {

// T = 4 steps of N = 2 environments, gamma 0.99, lambda 0.95 (gamma lambda = 0.9405).
// Env 0 reaches a terminal state at step 1; env 1 times out at step 1.
TEST(RolloutStorageTest, GaeAndReturnsMatchHandComputedExample) {
  RolloutStorage s;
  s.Resize(4, 2, 1, 1, 1);
  const float r[4][2] = {{1, 1}, {2, 1}, {3, 1}, {4, 1}};
  const float v[4][2] = {{0.5f, 2}, {1.0f, 2}, {1.5f, 2}, {2.0f, 2}};
  const std::uint8_t done[4][2] = {{0, 0}, {1, 1}, {0, 0}, {0, 0}};
  const std::vector<std::uint8_t> time_outs[4] = {{0, 0}, {0, 1}, {0, 0}, {0, 0}};
  for (int t = 0; t < 4; ++t) {
    for (int e = 0; e < 2; ++e) {
      s.rewards[t * 2 + e] = r[t][e];
      s.values[t * 2 + e] = v[t][e];
      s.dones[t * 2 + e] = done[t][e];
    }
    BootstrapTimeOuts(0.99f, s.values.segment(t * 2, 2), time_outs[t], s.rewards.segment(t * 2, 2));
  }
  // Time-out bootstrap: r = 1 + 0.99 * V(s_1) = 1 + 0.99 * 2 = 2.98; the terminal gets none.
  EXPECT_FLOAT_EQ(s.rewards[1 * 2 + 1], 2.98f);
  EXPECT_FLOAT_EQ(s.rewards[1 * 2 + 0], 2.0f);
  nn::Vector last(2);
  last << 2.5f, 3.0f;
  ComputeReturns(0.99f, 0.95f, last, &s);
  // Env 0:
  //  t=3: delta = 4 + .99 * 2.5 - 2.0 = 4.475                  A = 4.475       R = 6.475
  //  t=2: delta = 3 + .99 * 2.0 - 1.5 = 3.48   A = 3.48 + .9405 * 4.475 = 7.6887375  R = 9.1887375
  //  t=1: terminal: delta = 2 - 1.0 = 1.0                        A = 1.0         R = 2.0
  //  t=0: delta = 1 + .99 * 1.0 - 0.5 = 1.49   A = 1.49 + .9405 * 1.0 = 2.4305    R = 2.9305
  // Env 1:
  //  t=3: delta = 1 + .99 * 3 - 2 = 1.97                        A = 1.97        R = 3.97
  //  t=2: delta = 1 + .99 * 2 - 2 = 0.98       A = 0.98 + .9405 * 1.97 = 2.832785  R = 4.832785
  //  t=1: time-out (done): delta = 2.98 - 2 = 0.98               A = 0.98        R = 2.98
  //  t=0: delta = 1 + .99 * 2 - 2 = 0.98       A = 0.98 + .9405 * 0.98 = 1.90169   R = 3.90169
  const double A[4][2] = {{2.4305, 1.90169}, {1.0, 0.98}, {7.6887375, 2.832785}, {4.475, 1.97}};
  const double R[4][2] = {{2.9305, 3.90169}, {2.0, 2.98}, {9.1887375, 4.832785}, {6.475, 3.97}};
  for (int t = 0; t < 4; ++t) {
    for (int e = 0; e < 2; ++e) {
      EXPECT_NEAR(s.advantages[t * 2 + e], A[t][e], 2e-6) << "t " << t << " env " << e;
      EXPECT_NEAR(s.returns[t * 2 + e], R[t][e], 2e-6) << "t " << t << " env " << e;
    }
  }
  // Normalised over the batch with torch.std (n - 1).
  NormalizeAdvantages(&s);
  double mean = 0, sq = 0;
  for (int t = 0; t < 4; ++t) {
    for (int e = 0; e < 2; ++e) mean += A[t][e] / 8;
  }
  for (int t = 0; t < 4; ++t) {
    for (int e = 0; e < 2; ++e) sq += (A[t][e] - mean) * (A[t][e] - mean);
  }
  const double std = std::sqrt(sq / 7);
  for (int t = 0; t < 4; ++t) {
    for (int e = 0; e < 2; ++e) {
      EXPECT_NEAR(s.advantages[t * 2 + e], (A[t][e] - mean) / (std + 1e-8), 1e-5);
    }
  }
}

}  // namespace
}  // namespace springbok::ppo
