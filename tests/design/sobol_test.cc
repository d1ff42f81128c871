// Scrambled Sobol points: in the cube, deterministic per seed, and stratified like a (t, m, s)-net.
#include "design/sobol.h"

#include <gtest/gtest.h>

#include <set>

namespace springbok::design {
namespace {

TEST(SobolTest, PointsAreInTheCubeAndDeterministicPerSeed) {
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    const Eigen::MatrixXd a = ScrambledSobol(5, seed).Points(0, 64);
    EXPECT_TRUE((a.array() >= 0.0).all() && (a.array() < 1.0).all());
    EXPECT_EQ(a, ScrambledSobol(5, seed).Points(0, 64));
    // A later block starts where the first left off.
    EXPECT_EQ(ScrambledSobol(5, seed).Points(10, 3), a.middleCols(10, 3));
    EXPECT_NE(a, ScrambledSobol(5, seed + 1).Points(0, 64));
  }
}

TEST(SobolTest, FirstPowerOfTwoPointsStratifyEachCoordinate) {
  // Each one-dimensional projection of the first 2^m points of a digitally shifted Sobol sequence
  // has exactly one point in each interval [k / 2^m, (k + 1) / 2^m).
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    const int m = 6, count = 1 << m;
    const Eigen::MatrixXd p = ScrambledSobol(4, seed).Points(0, count);
    for (int j = 0; j < 4; ++j) {
      std::set<int> cells;
      for (int c = 0; c < count; ++c) cells.insert(static_cast<int>(p(j, c) * count));
      EXPECT_EQ(static_cast<int>(cells.size()), count) << "seed " << seed << " dim " << j;
    }
  }
}

TEST(SobolTest, RejectsBadArguments) {
  EXPECT_THROW(ScrambledSobol(0, 1), std::invalid_argument);
  EXPECT_THROW(ScrambledSobol(2, 1).Points(-1, 2), std::invalid_argument);
}

}  // namespace
}  // namespace springbok::design
