#include "terrains/heightfield.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "terrains/random.h"

namespace springbok::terrains {
namespace {

constexpr double kTol = 1e-12;

// A field whose vertex heights are f(x, y) at the vertex positions.
template <typename F>
Heightfield Sampled(int nx, int ny, double cell, Eigen::Vector2d origin, Interpolation mode, F f) {
  std::vector<double> h(static_cast<std::size_t>(nx) * ny);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      h[static_cast<std::size_t>(j) * nx + i] = f(origin.x() + i * cell, origin.y() + j * cell);
    }
  }
  return Heightfield(nx, ny, cell, origin, std::move(h), mode);
}

TEST(HeightfieldTest, PlaneIsReproducedWithItsNormal) {
  const double a = 0.3, b = -0.4, c = 0.25;
  const auto plane = [&](double x, double y) { return a + b * x + c * y; };
  const Heightfield hf = Sampled(9, 7, 0.25, {-1.3, 0.7}, Interpolation::kSmooth, plane);
  const Eigen::Vector3d n_expected = Eigen::Vector3d(-b, -c, 1.0).normalized();
  SplitMix64 rng(1);
  for (int k = 0; k < 500; ++k) {
    const double x = rng.Uniform(-1.3, -1.3 + 8 * 0.25);
    const double y = rng.Uniform(0.7, 0.7 + 6 * 0.25);
    EXPECT_NEAR(hf.Height(x, y), plane(x, y), kTol);
    EXPECT_LT((hf.Normal(x, y) - n_expected).norm(), kTol);
  }
}

TEST(HeightfieldTest, BilinearPatchMatchesFormulaAndGradient) {
  // One cell, corners h00, h10, h01, h11 (a saddle-like, non-planar patch).
  const double h00 = 0.1, h10 = 0.7, h01 = -0.2, h11 = 0.4, cell = 0.5;
  const Heightfield hf(2, 2, cell, {1.0, 2.0}, {h00, h10, h01, h11}, Interpolation::kSmooth);
  for (double fx : {0.0, 0.2, 0.5, 0.9, 1.0}) {
    for (double fy : {0.0, 0.3, 0.75, 1.0}) {
      const double x = 1.0 + fx * cell, y = 2.0 + fy * cell;
      const double expected =
          h00 * (1 - fx) * (1 - fy) + h10 * fx * (1 - fy) + h01 * (1 - fx) * fy + h11 * fx * fy;
      EXPECT_NEAR(hf.Height(x, y), expected, kTol) << fx << " " << fy;
      const double dzdx = ((h10 - h00) * (1 - fy) + (h11 - h01) * fy) / cell;
      const double dzdy = ((h01 - h00) * (1 - fx) + (h11 - h10) * fx) / cell;
      const Eigen::Vector3d n = Eigen::Vector3d(-dzdx, -dzdy, 1).normalized();
      EXPECT_LT((hf.Normal(x, y) - n).norm(), kTol);
    }
  }
  // The corners are exact, bit for bit.
  EXPECT_EQ(hf.Height(1.0, 2.0), h00);
  EXPECT_EQ(hf.Height(1.5, 2.5), h11);
}

TEST(HeightfieldTest, BlockyStepIsFlatTopsWithAWall) {
  // 3 x 1 cells: x in [0, 0.5) at 0, [0.5, 1.5] at 0.2 (cell tops are the low-corner vertices).
  const std::vector<double> h = {0.0, 0.2, 0.2, 0.2, /*row j=1*/ 9.0, 9.0, 9.0, 9.0};
  const Heightfield hf(4, 2, 0.5, {0.0, 0.0}, h, Interpolation::kBlocky);
  EXPECT_EQ(hf.Height(0.0, 0.2), 0.0);
  EXPECT_EQ(hf.Height(0.49, 0.49), 0.0);
  EXPECT_EQ(hf.Height(0.5, 0.2), 0.2);  // the wall belongs to the higher-index cell
  EXPECT_EQ(hf.Height(1.2, 0.5), 0.2);  // the far edge belongs to the last cell, not row j=1
  EXPECT_EQ(hf.Normal(0.3, 0.3), Eigen::Vector3d::UnitZ());
  EXPECT_EQ(hf.Normal(0.7, 0.3), Eigen::Vector3d::UnitZ());
  EXPECT_EQ(hf.MaxHeight(0.0, 0.0, 0.49, 0.5), 0.0);
  EXPECT_EQ(hf.MaxHeight(0.0, 0.0, 0.5, 0.5), 0.2);
  EXPECT_EQ(hf.CellMode(0, 0), Interpolation::kBlocky);
  const CellCoord c = hf.CellAt(0.75, 0.25);
  EXPECT_EQ(c.i, 1);
  EXPECT_EQ(c.j, 0);
  EXPECT_NEAR(c.fx, 0.5, kTol);
  EXPECT_NEAR(c.fy, 0.5, kTol);
}

TEST(HeightfieldTest, AllSmoothOnlyWithoutABlockyCell) {
  const std::vector<double> h(9, 0.2);
  EXPECT_TRUE(
      Heightfield(3, 3, 0.1, Eigen::Vector2d::Zero(), h, Interpolation::kSmooth).all_smooth());
  EXPECT_FALSE(
      Heightfield(3, 3, 0.1, Eigen::Vector2d::Zero(), h, Interpolation::kBlocky).all_smooth());
  std::vector<Interpolation> modes(4, Interpolation::kSmooth);
  modes[3] = Interpolation::kBlocky;
  EXPECT_FALSE(Heightfield(3, 3, 0.1, Eigen::Vector2d::Zero(), h, modes).all_smooth());
}

TEST(HeightfieldTest, OutOfRangeClampsToTheEdge) {
  const auto slope = [](double x, double y) { return 0.5 * x - 0.25 * y; };
  const Heightfield hf = Sampled(5, 4, 0.5, {0.0, 0.0}, Interpolation::kSmooth, slope);
  // x beyond the far edge (2.0): height continues the edge value, slope along x vanishes.
  EXPECT_NEAR(hf.Height(7.0, 0.6), slope(2.0, 0.6), kTol);
  EXPECT_NEAR(hf.Height(-3.0, -4.0), slope(0.0, 0.0), kTol);
  EXPECT_NEAR(hf.Height(1e300, -1e300), slope(2.0, 0.0), kTol);
  const Eigen::Vector3d n = hf.Normal(7.0, 0.6);
  EXPECT_LT((n - Eigen::Vector3d(0.0, 0.25, 1.0).normalized()).norm(), kTol);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NEAR(hf.Height(nan, nan), slope(0.0, 0.0), kTol);
  EXPECT_TRUE(hf.Normal(nan, 0.3).allFinite());
  EXPECT_TRUE(std::isfinite(hf.MaxHeight(nan, nan, nan, nan)));
  const CellCoord c = hf.CellAt(-10.0, 50.0);
  EXPECT_EQ(c.i, 0);
  EXPECT_EQ(c.j, 2);
  EXPECT_TRUE(c.clamped_x);
  EXPECT_TRUE(c.clamped_y);
  EXPECT_EQ(hf.VertexHeight(-5, 100), hf.VertexHeight(0, 3));
  EXPECT_EQ(hf.CellMode(-1, 99), Interpolation::kSmooth);
  EXPECT_EQ(hf.CellHeight(-3, 99, 0.0, 1.0), hf.CellHeight(0, 2, 0.0, 1.0));
  // A rectangle entirely outside sees the edge values only.
  EXPECT_NEAR(hf.MaxHeight(5.0, -3.0, 6.0, -2.0), slope(2.0, 0.0), kTol);
}

TEST(HeightfieldTest, RejectsBadInput) {
  EXPECT_THROW(Heightfield(1, 3, 0.1, {0, 0}, {0, 0, 0}, Interpolation::kSmooth),
               std::invalid_argument);
  EXPECT_THROW(Heightfield(2, 2, 0.0, {0, 0}, {0, 0, 0, 0}, Interpolation::kSmooth),
               std::invalid_argument);
  EXPECT_THROW(Heightfield(2, 2, 0.1, {0, 0}, {0, 0, 0}, Interpolation::kSmooth),
               std::invalid_argument);
  EXPECT_THROW(Heightfield(2, 2, 0.1, {0, 0}, {0, 0, 0, NAN}, Interpolation::kSmooth),
               std::invalid_argument);
  EXPECT_THROW(Heightfield(3, 2, 0.1, {0, 0}, {0, 0, 0, 0, 0, 0},
                           std::vector<Interpolation>(1, Interpolation::kSmooth)),
               std::invalid_argument);
}

// Reference maximum without the sparse table: every cell the clamped rectangle touches (floor
// rule at its ends), each over its covered sub-rectangle, whose maximum is at a corner for a
// bilinear cell (linear along each axis) and is the top for a blocky one.
double ReferenceMax(const Heightfield& hf, double x0, double y0, double x1, double y1) {
  const Eigen::Vector2d lo = hf.origin(), hi = hf.far_corner();
  const double c = hf.cell_size();
  const double u0 = (std::clamp(x0, lo.x(), hi.x()) - lo.x()) / c;
  const double u1 = (std::clamp(x1, lo.x(), hi.x()) - lo.x()) / c;
  const double v0 = (std::clamp(y0, lo.y(), hi.y()) - lo.y()) / c;
  const double v1 = (std::clamp(y1, lo.y(), hi.y()) - lo.y()) / c;
  const auto cell = [](double u, int n) { return std::min(static_cast<int>(u), n - 2); };
  double best = -std::numeric_limits<double>::infinity();
  for (int j = cell(v0, hf.ny()); j <= cell(v1, hf.ny()); ++j) {
    for (int i = cell(u0, hf.nx()); i <= cell(u1, hf.nx()); ++i) {
      for (double fx : {std::max(u0 - i, 0.0), std::min(u1 - i, 1.0)}) {
        for (double fy : {std::max(v0 - j, 0.0), std::min(v1 - j, 1.0)}) {
          best = std::max(best, hf.CellHeight(i, j, fx, fy));
        }
      }
    }
  }
  return best;
}

// A lower bound on the maximum: Height at every (x, y) with x in {x_min, x_max, the grid lines
// between} and likewise y, all points of the rectangle.
double GridPointMax(const Heightfield& hf, double x0, double y0, double x1, double y1) {
  const Eigen::Vector2d lo = hf.origin(), hi = hf.far_corner();
  x0 = std::clamp(x0, lo.x(), hi.x());
  x1 = std::clamp(x1, lo.x(), hi.x());
  y0 = std::clamp(y0, lo.y(), hi.y());
  y1 = std::clamp(y1, lo.y(), hi.y());
  std::vector<double> xs = {x0, x1}, ys = {y0, y1};
  for (int i = 0; i < hf.nx(); ++i) {
    const double x = hf.VertexPosition(i, 0).x();
    if (x > x0 && x < x1) xs.push_back(x);
  }
  for (int j = 0; j < hf.ny(); ++j) {
    const double y = hf.VertexPosition(0, j).y();
    if (y > y0 && y < y1) ys.push_back(y);
  }
  double best = -std::numeric_limits<double>::infinity();
  for (double x : xs) {
    for (double y : ys) best = std::max(best, hf.Height(x, y));
  }
  return best;
}

enum class ModeMix { kSmooth, kBlocky, kMixed };

Heightfield RandomField(int nx, int ny, ModeMix mix, std::uint64_t seed) {
  SplitMix64 rng(seed);
  std::vector<double> h(static_cast<std::size_t>(nx) * ny);
  for (double& z : h) z = rng.Uniform(-1.0, 1.0);
  std::vector<Interpolation> modes(static_cast<std::size_t>(nx - 1) * (ny - 1));
  for (Interpolation& m : modes) {
    const bool blocky = mix == ModeMix::kBlocky || (mix == ModeMix::kMixed && rng.Below(2) == 1);
    m = blocky ? Interpolation::kBlocky : Interpolation::kSmooth;
  }
  return Heightfield(nx, ny, 0.125, {-1.5, 0.75}, std::move(h), std::move(modes));
}

class MaxHeightTest : public ::testing::TestWithParam<ModeMix> {};

TEST_P(MaxHeightTest, MatchesBruteForceOnRandomRectangles) {
  // A small odd-sized field and one large enough for every sparse-table level (>= 32 cells).
  for (const auto& [nx, ny] : {std::pair{13, 9}, std::pair{150, 90}}) {
    const Heightfield hf = RandomField(nx, ny, GetParam(), 7 + nx);
    const Eigen::Vector2d lo = hf.origin(), hi = hf.far_corner();
    SplitMix64 rng(42);
    for (int k = 0; k < 3000; ++k) {
      // Sizes from a fraction of a cell to more than the whole grid; some rectangles outside.
      const double scale = std::pow(2.0, rng.Uniform(-4.0, 1.0)) * (hi - lo).maxCoeff();
      const double x0 = rng.Uniform(lo.x() - 1.0, hi.x() + 0.5);
      const double y0 = rng.Uniform(lo.y() - 1.0, hi.y() + 0.5);
      const double x1 = x0 + scale * rng.Unit();
      const double y1 = y0 + scale * rng.Unit();
      const double fast = hf.MaxHeight(x0, y0, x1, y1);
      ASSERT_EQ(fast, ReferenceMax(hf, x0, y0, x1, y1))
          << "rect [" << x0 << ", " << x1 << "] x [" << y0 << ", " << y1 << "]";
      ASSERT_GE(fast, GridPointMax(hf, x0, y0, x1, y1) - kTol);
      // Without mode seams the grid points attain the maximum (the dyadic cell size and origin
      // put them exactly on the grid lines, so the floor rule picks the intended cell).
      if (GetParam() != ModeMix::kMixed) {
        ASSERT_NEAR(fast, GridPointMax(hf, x0, y0, x1, y1), kTol);
      }
      EXPECT_EQ(fast, hf.MaxHeight(x1, y1, x0, y0));  // swapped bounds
      // Conservative at random points of the rectangle.
      for (int s = 0; s < 8; ++s) {
        const double x = rng.Uniform(x0, x1), y = rng.Uniform(y0, y1);
        ASSERT_LE(hf.Height(x, y), fast + kTol);
      }
    }
  }
}

std::string MixName(const ::testing::TestParamInfo<ModeMix>& param) {
  return param.param == ModeMix::kSmooth ? "Smooth"
                                         : (param.param == ModeMix::kBlocky ? "Blocky" : "Mixed");
}

INSTANTIATE_TEST_SUITE_P(Modes, MaxHeightTest,
                         ::testing::Values(ModeMix::kSmooth, ModeMix::kBlocky, ModeMix::kMixed),
                         MixName);

// A level field (every vertex at one height) answers MaxHeight without the table: the same
// value as the reference over any rectangle, inside the grid or not, in either mode.
TEST(HeightfieldTest, MaxHeightOfALevelFieldIsItsHeight) {
  for (const Interpolation mode : {Interpolation::kSmooth, Interpolation::kBlocky}) {
    const Heightfield hf(21, 17, 0.1, {-1.0, -0.5}, std::vector<double>(21 * 17, 0.3), mode);
    SplitMix64 rng(9);
    for (int k = 0; k < 500; ++k) {
      const double x0 = rng.Uniform(-3.0, 3.0), y0 = rng.Uniform(-3.0, 3.0);
      const double x1 = x0 + rng.Uniform(0.0, 2.0), y1 = y0 + rng.Uniform(0.0, 2.0);
      ASSERT_EQ(hf.MaxHeight(x0, y0, x1, y1), 0.3);
      ASSERT_EQ(ReferenceMax(hf, x0, y0, x1, y1), 0.3);
    }
  }
}

TEST(HeightfieldTest, MaxHeightIsConservativeWithNonDyadicCells) {
  SplitMix64 rng(3);
  std::vector<double> h(61 * 47);
  for (double& z : h) z = rng.Uniform(-0.3, 0.3);
  const Heightfield hf(61, 47, 0.1, {0.37, -2.11}, h, Interpolation::kSmooth);
  for (int k = 0; k < 2000; ++k) {
    const double x0 = rng.Uniform(0.0, 6.5), y0 = rng.Uniform(-2.5, 2.5);
    const double x1 = x0 + rng.Uniform(0.0, 2.0), y1 = y0 + rng.Uniform(0.0, 2.0);
    const double m = hf.MaxHeight(x0, y0, x1, y1);
    for (int s = 0; s < 10; ++s) {
      ASSERT_LE(hf.Height(rng.Uniform(x0, x1), rng.Uniform(y0, y1)), m + kTol);
    }
    ASSERT_LE(std::max(hf.Height(x0, y0), hf.Height(x1, y1)), m + kTol);
  }
  EXPECT_EQ(hf.MaxHeight(-100, -100, 100, 100), hf.max_height());
}

}  // namespace
}  // namespace springbok::terrains
