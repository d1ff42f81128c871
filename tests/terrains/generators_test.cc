#include "terrains/generators.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace springbok::terrains {
namespace {

constexpr double kTol = 1e-12;

GeneratorParams Params(double difficulty, std::uint64_t seed) {
  GeneratorParams p;
  p.difficulty = difficulty;
  p.seed = seed;
  return p;
}

std::vector<double> Heights(const Heightfield& hf) {
  return {hf.heights().begin(), hf.heights().end()};
}

class EveryTypeTest : public ::testing::TestWithParam<TerrainType> {};

TEST_P(EveryTypeTest, DeterministicFiniteAndWithinDocumentedBounds) {
  const TerrainType type = GetParam();
  for (double d : {0.0, 0.3, 1.0}) {
    for (std::uint64_t seed : {0u, 1u, 12345u}) {
      const GeneratorParams p = Params(d, seed);
      const Heightfield a = Generate(type, p);
      const Heightfield b = Generate(type, p);
      EXPECT_EQ(Heights(a), Heights(b)) << TerrainTypeName(type);
      EXPECT_EQ(a.nx(), 81);
      EXPECT_EQ(a.ny(), 81);
      EXPECT_DOUBLE_EQ(a.cell_size(), 0.1);
      const HeightRange range = DocumentedBounds(type, p);
      for (double z : a.heights()) {
        ASSERT_TRUE(std::isfinite(z));
        ASSERT_GE(z, range.min - kTol) << TerrainTypeName(type) << " d=" << d;
        ASSERT_LE(z, range.max + kTol) << TerrainTypeName(type) << " d=" << d;
      }
    }
  }
}

TEST_P(EveryTypeTest, FactoryNameAndModeAgree) {
  const TerrainType type = GetParam();
  EXPECT_EQ(ParseTerrainType(TerrainTypeName(type)), type);
  const bool blocky = type == TerrainType::kStairsUp || type == TerrainType::kStairsDown ||
                      type == TerrainType::kSteppingStones || type == TerrainType::kObstacles;
  const Heightfield hf = Generate(type, Params(0.5, 3));
  for (Interpolation m : hf.cell_modes()) {
    ASSERT_EQ(m, blocky ? Interpolation::kBlocky : Interpolation::kSmooth);
  }
}

std::string TypeName(const ::testing::TestParamInfo<TerrainType>& param) {
  return std::string(TerrainTypeName(param.param));
}

INSTANTIATE_TEST_SUITE_P(AllTypes, EveryTypeTest, ::testing::ValuesIn(kAllTerrainTypes), TypeName);

TEST(GeneratorsTest, DifferentSeedsGiveDifferentHeights) {
  for (TerrainType type : {TerrainType::kRough, TerrainType::kHills, TerrainType::kObstacles}) {
    EXPECT_NE(Heights(Generate(type, Params(0.5, 1))), Heights(Generate(type, Params(0.5, 2))))
        << TerrainTypeName(type);
  }
  // Stones differ by the lattice phase only: several seeds must give several layouts.
  std::set<std::vector<double>> layouts;
  for (std::uint64_t seed = 0; seed < 8; ++seed) {
    layouts.insert(Heights(SteppingStones(Params(0.5, seed))));
  }
  EXPECT_GT(layouts.size(), 4u);
}

TEST(GeneratorsTest, DifficultyZeroRoughAndHillsAreFlat) {
  for (double z : RandomRough(Params(0.0, 9)).heights()) ASSERT_EQ(z, 0.0);
  for (double z : PerlinHills(Params(0.0, 9)).heights()) ASSERT_EQ(z, 0.0);
  for (double z : Flat(Params(0.7, 9)).heights()) ASSERT_EQ(z, 0.0);
}

TEST(GeneratorsTest, RoughAndHillsUseTheirAmplitude) {
  const Heightfield rough = RandomRough(Params(1.0, 4));
  EXPECT_GT(rough.max_height(), 0.045);
  EXPECT_LT(rough.min_height(), -0.045);
  // fBm rarely reaches its bound; it should still span a good part of it.
  const Heightfield hills = PerlinHills(Params(1.0, 4));
  EXPECT_GT(hills.max_height() - hills.min_height(), 0.2);
}

TEST(GeneratorsTest, StairsHaveTheRightStepHeightAndWidth) {
  const double d = 0.5;
  const double step = 0.05 + 0.15 * d;
  const int num_steps = 10;  // (8 m - 2 m platform) / 2 / 0.3 m
  for (bool up : {true, false}) {
    const Heightfield hf = PyramidStairs(Params(d, 0), up);
    const double sign = up ? 1.0 : -1.0;
    // Walk the centre line y = 4.05 m from the edge inwards, cell by cell.
    std::vector<double> line;
    for (int i = 0; i < 40; ++i) line.push_back(hf.Height((i + 0.5) * 0.1, 4.05));
    EXPECT_EQ(line.front(), 0.0);
    int changes = 0;
    int run = 1;
    for (std::size_t i = 1; i < line.size(); ++i) {
      if (line[i] == line[i - 1]) {
        ++run;
        continue;
      }
      EXPECT_NEAR(line[i] - line[i - 1], sign * step, kTol) << "at cell " << i;
      EXPECT_EQ(run, 3) << "step width at cell " << i;  // 0.3 m = 3 cells
      ++changes;
      run = 1;
    }
    EXPECT_EQ(changes, num_steps);
    EXPECT_NEAR(hf.Height(4.0, 4.0), sign * num_steps * step, kTol);  // the platform
  }
}

TEST(GeneratorsTest, SlopeFacesHaveTheDocumentedAngle) {
  for (double d : {0.2, 1.0}) {
    const double angle = 25.0 * d * std::numbers::pi / 180.0;
    for (bool up : {true, false}) {
      const Heightfield hf = PyramidSlope(Params(d, 0), up);
      // Inside the x = 0 face (distance to the x-edge is the smallest) and the y = 8 face.
      for (const Eigen::Vector2d& p : {Eigen::Vector2d(1.03, 3.91), Eigen::Vector2d(4.2, 7.14)}) {
        const Eigen::Vector3d n = hf.Normal(p.x(), p.y());
        EXPECT_NEAR(std::acos(n.z()), angle, 1e-9);
      }
      EXPECT_NEAR(hf.Height(4.0, 4.0), (up ? 1 : -1) * std::tan(angle) * 3.0, 1e-12);
      EXPECT_EQ(hf.Height(0.0, 4.0), 0.0);
    }
  }
}

TEST(GeneratorsTest, SteppingStonesHaveTheirSizeGapAndPit) {
  // d = 0.4: stones 0.70 m = 7 cells, gaps 0.13 m -> 1 cell; d = 0.8: 4 cells and 2 cells.
  for (const auto& [d, stone, gap] : {std::tuple{0.4, 7, 1}, std::tuple{0.8, 4, 2}}) {
    const Heightfield hf = SteppingStones(Params(d, 5));
    EXPECT_EQ(hf.Height(4.0, 4.0), 0.0);  // platform
    EXPECT_EQ(hf.min_height(), -1.0);
    // Run lengths along rows j = 0..9 (outside the platform), interior runs only.
    bool saw_stone_row = false;
    for (int j = 0; j < 10; ++j) {
      std::vector<std::pair<double, int>> runs;
      for (int i = 0; i < hf.num_cells_x(); ++i) {
        const double z = hf.VertexHeight(i, j);
        if (runs.empty() || runs.back().first != z) runs.push_back({z, 0});
        ++runs.back().second;
      }
      for (std::size_t r = 1; r + 1 < runs.size(); ++r) {
        saw_stone_row = true;
        EXPECT_EQ(runs[r].second, runs[r].first == 0.0 ? stone : gap) << "row " << j;
      }
    }
    EXPECT_TRUE(saw_stone_row);
  }
}

TEST(GeneratorsTest, ObstaclesHaveBoundedHeightsAndAClearPlatform) {
  const double d = 0.6;
  const double h_max = 0.05 + 0.2 * d;
  const Heightfield hf = DiscreteObstacles(Params(d, 11));
  EXPECT_EQ(hf.MaxHeight(3.05, 3.05, 4.95, 4.95), 0.0);
  int raised = 0;
  for (double z : hf.heights()) {
    if (z == 0.0) continue;
    ++raised;
    EXPECT_GE(std::abs(z), 0.5 * h_max - kTol);
    EXPECT_LE(std::abs(z), h_max + kTol);
  }
  EXPECT_GT(raised, 1000);
}

TEST(GeneratorsTest, RejectsBadParameters) {
  GeneratorParams p;
  p.difficulty = 1.5;
  EXPECT_THROW(Generate(TerrainType::kRough, p), std::invalid_argument);
  p = GeneratorParams{};
  p.cell_size = 0.0;
  EXPECT_THROW(Flat(p), std::invalid_argument);
  p = GeneratorParams{};
  p.size_x = 0.1;
  EXPECT_THROW(Flat(p), std::invalid_argument);
  p = GeneratorParams{};
  p.size_x = p.size_y = 1e12;  // 1e26 vertices: an error, not an allocation failure
  EXPECT_THROW(Flat(p), std::invalid_argument);
  p = GeneratorParams{};
  p.cell_size = 1e-5;
  EXPECT_THROW(Flat(p), std::invalid_argument);
  EXPECT_THROW(ParseTerrainType("lava"), std::invalid_argument);
}

}  // namespace
}  // namespace springbok::terrains
