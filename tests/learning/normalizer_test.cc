#include "learning/ppo/normalizer.h"

#include <gtest/gtest.h>

#include <random>

namespace springbok::ppo {
namespace {

TEST(RunningNormalizerTest, ChunkedUpdatesEqualStatisticsOfAllRows) {
  std::mt19937_64 rng(1);
  std::normal_distribution<float> n(0.0f, 1.0f);
  nn::Matrix X(1000, 3);
  for (int i = 0; i < 1000; ++i) {
    X(i, 0) = 5.0f + 2.0f * n(rng);
    X(i, 1) = -1.0f + 0.1f * n(rng);
    X(i, 2) = 100.0f * n(rng);
  }
  RunningNormalizer norm;
  norm.Reset(3);
  for (int r = 0; r < 1000; r += 137) norm.Update(X.middleRows(r, std::min(137, 1000 - r)));
  EXPECT_EQ(norm.count, 1000.0);
  const Eigen::MatrixXd Xd = X.cast<double>();
  for (int j = 0; j < 3; ++j) {
    const double mean = Xd.col(j).mean();
    const double var = (Xd.col(j).array() - mean).square().mean();
    EXPECT_NEAR(norm.mean[j], mean, 1e-9 * (1 + std::abs(mean)));
    EXPECT_NEAR(norm.var[j], var, 1e-9 * var);
  }
  nn::Matrix Y(1000, 3);
  norm.Apply(X, Y);
  const Eigen::MatrixXd Yd = Y.cast<double>();
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(Yd.col(j).mean(), 0.0, 1e-5);
    EXPECT_NEAR((Yd.col(j).array() - Yd.col(j).mean()).square().mean(), 1.0, 1e-4);
  }
}

}  // namespace
}  // namespace springbok::ppo
