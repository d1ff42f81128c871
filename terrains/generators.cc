#include "terrains/generators.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "terrains/random.h"

namespace springbok::terrains {
namespace {

// Mapping constants of the table in generators.h.
constexpr double kRoughAmplitude = 0.05;           // [m] at d = 1
constexpr double kHillsAmplitude = 0.4;            // [m] at d = 1
constexpr double kMaxSlopeDeg = 25.0;              // [deg] at d = 1
constexpr double kStepWidth = 0.3;                 // [m]
constexpr double kStepHeightMin = 0.05;            // [m] at d = 0
constexpr double kStepHeightRange = 0.15;          // [m] added at d = 1
constexpr double kStoneSizeMax = 1.0;              // [m] at d = 0
constexpr double kStoneSizeRange = 0.75;           // [m] removed at d = 1
constexpr double kStoneGapMin = 0.05;              // [m] at d = 0
constexpr double kStoneGapRange = 0.20;            // [m] added at d = 1
constexpr double kPitDepth = 1.0;                  // [m]
constexpr double kObstacleHeightMin = 0.05;        // [m] at d = 0
constexpr double kObstacleHeightRange = 0.20;      // [m] added at d = 1
constexpr double kObstacleSideMin = 1.0;           // [m]
constexpr double kObstacleSideMax = 2.0;           // [m]
constexpr double kObstaclesPerArea = 20.0 / 64.0;  // [1/m^2], legged_gym's 20 per 8 m x 8 m

constexpr std::array<std::string_view, kAllTerrainTypes.size()> kNames = {
    "flat",      "rough",       "hills",           "slope_up", "slope_down",
    "stairs_up", "stairs_down", "stepping_stones", "obstacles"};

// Grid dimensions of a tile.
struct TileGrid {
  int ncx;      // cells along x
  int ncy;      // cells along y
  double cell;  // [m]
  int nx() const { return ncx + 1; }
  int ny() const { return ncy + 1; }
  double lx() const { return ncx * cell; }
  double ly() const { return ncy * cell; }
};

TileGrid MakeGrid(const GeneratorParams& p) {
  ValidateParams(p);
  return {static_cast<int>(std::lround(p.size_x / p.cell_size)),
          static_cast<int>(std::lround(p.size_y / p.cell_size)), p.cell_size};
}

// Distance from the tile centre to where the central platform begins, measured from the edge:
// e_max = (min(Lx, Ly) - platform) / 2, at least 0 [m].
double PlatformEdgeDistance(const TileGrid& g, double platform) {
  return std::max(0.0, 0.5 * (std::min(g.lx(), g.ly()) - platform));
}

// A smooth tile whose vertex (i, j) has height shape(x, y) at x = i cell, y = j cell.
template <typename Shape>
Heightfield SmoothTile(const TileGrid& g, Shape shape) {
  std::vector<double> h(static_cast<std::size_t>(g.nx()) * g.ny());
  for (int j = 0; j < g.ny(); ++j) {
    for (int i = 0; i < g.nx(); ++i) h[static_cast<std::size_t>(j) * g.nx() + i] = shape(i, j);
  }
  return Heightfield(g.nx(), g.ny(), g.cell, Eigen::Vector2d::Zero(), std::move(h),
                     Interpolation::kSmooth);
}

// A blocky tile from per-cell tops (ncx x ncy, x fastest). The unused last row and column of
// vertices repeat their neighbouring cell so that the vertex range equals the cell range.
Heightfield BlockyTile(const TileGrid& g, const std::vector<double>& tops) {
  std::vector<double> h(static_cast<std::size_t>(g.nx()) * g.ny());
  for (int j = 0; j < g.ny(); ++j) {
    for (int i = 0; i < g.nx(); ++i) {
      const int ci = std::min(i, g.ncx - 1);
      const int cj = std::min(j, g.ncy - 1);
      h[static_cast<std::size_t>(j) * g.nx() + i] = tops[static_cast<std::size_t>(cj) * g.ncx + ci];
    }
  }
  return Heightfield(g.nx(), g.ny(), g.cell, Eigen::Vector2d::Zero(), std::move(h),
                     Interpolation::kBlocky);
}

// True if the centre of cell (i, j) lies in the central platform square of side `platform`.
bool InPlatform(const TileGrid& g, int i, int j, double platform) {
  const double x = (i + 0.5) * g.cell - 0.5 * g.lx();
  const double y = (j + 0.5) * g.cell - 0.5 * g.ly();
  return std::abs(x) <= 0.5 * platform && std::abs(y) <= 0.5 * platform;
}

double StepHeight(double d) { return kStepHeightMin + kStepHeightRange * d; }
int NumSteps(const TileGrid& g, double platform) {
  return static_cast<int>(std::floor(PlatformEdgeDistance(g, platform) / kStepWidth));
}
double SlopeTan(double d) { return std::tan(kMaxSlopeDeg * d * std::numbers::pi / 180.0); }
double ObstacleHeight(double d) { return kObstacleHeightMin + kObstacleHeightRange * d; }

// 2D Perlin gradient noise with quintic fade and 8 unit gradients chosen by hashing the lattice
// point; its range is [-sqrt(1/2), sqrt(1/2)] for unit gradients.
double Perlin(std::uint64_t seed, double x, double y) {
  constexpr double kR = 0.70710678118654752440;  // sqrt(1/2)
  constexpr double kGrad[8][2] = {{1, 0},   {-1, 0},   {0, 1},    {0, -1},
                                  {kR, kR}, {-kR, kR}, {kR, -kR}, {-kR, -kR}};
  const double xf = std::floor(x);
  const double yf = std::floor(y);
  const auto ix = static_cast<std::int64_t>(xf);
  const auto iy = static_cast<std::int64_t>(yf);
  const double tx = x - xf;
  const double ty = y - yf;
  const auto dot = [&](std::int64_t dx, std::int64_t dy) {
    const std::uint64_t k =
        HashKeys(seed, static_cast<std::uint64_t>(ix + dx), static_cast<std::uint64_t>(iy + dy)) &
        7u;
    return kGrad[k][0] * (tx - dx) + kGrad[k][1] * (ty - dy);
  };
  const auto fade = [](double t) { return t * t * t * (t * (t * 6.0 - 15.0) + 10.0); };
  const double sx = fade(tx);
  const double sy = fade(ty);
  const double n0 = dot(0, 0) + sx * (dot(1, 0) - dot(0, 0));
  const double n1 = dot(0, 1) + sx * (dot(1, 1) - dot(0, 1));
  return n0 + sy * (n1 - n0);
}

}  // namespace

std::string_view TerrainTypeName(TerrainType type) {
  const auto k = static_cast<std::size_t>(type);
  return k < kNames.size() ? kNames[k] : std::string_view("invalid");
}

TerrainType ParseTerrainType(std::string_view name) {
  for (std::size_t k = 0; k < kNames.size(); ++k) {
    if (kNames[k] == name) return kAllTerrainTypes[k];
  }
  std::string valid;
  for (const std::string_view n : kNames) valid += (valid.empty() ? "" : ", ") + std::string(n);
  throw std::invalid_argument("unknown terrain type '" + std::string(name) +
                              "'; valid types: " + valid);
}

void ValidateParams(const GeneratorParams& p) {
  const auto fail = [](const char* key, double value, const char* rule) {
    throw std::invalid_argument(std::string("terrain generator: ") + key + "=" +
                                std::to_string(value) + " " + rule);
  };
  if (!(p.cell_size > 0.0) || !std::isfinite(p.cell_size)) {
    fail("cell_size", p.cell_size, "must be finite and > 0");
  }
  if (!std::isfinite(p.size_x) || !(p.size_x >= 2.0 * p.cell_size)) {
    fail("size_x", p.size_x, "must be finite and at least 2 cells");
  }
  if (!std::isfinite(p.size_y) || !(p.size_y >= 2.0 * p.cell_size)) {
    fail("size_y", p.size_y, "must be finite and at least 2 cells");
  }
  const double vertices =
      (std::round(p.size_x / p.cell_size) + 1.0) * (std::round(p.size_y / p.cell_size) + 1.0);
  if (!(vertices <= kMaxHeightfieldVertices)) {
    fail("size_x * size_y / cell_size^2", vertices, "is more vertices than the limit of 2^27");
  }
  if (!(p.difficulty >= 0.0 && p.difficulty <= 1.0)) {
    fail("difficulty", p.difficulty, "must be in [0, 1]");
  }
  if (!(p.platform_size >= 0.0) || !std::isfinite(p.platform_size)) {
    fail("platform_size", p.platform_size, "must be finite and >= 0");
  }
}

HeightRange DocumentedBounds(TerrainType type, const GeneratorParams& p) {
  const TileGrid g = MakeGrid(p);
  const double d = p.difficulty;
  switch (type) {
    case TerrainType::kFlat:
      return {0.0, 0.0};
    case TerrainType::kRough:
      return {-kRoughAmplitude * d, kRoughAmplitude * d};
    case TerrainType::kHills:
      return {-kHillsAmplitude * d, kHillsAmplitude * d};
    case TerrainType::kSlopeUp:
      return {0.0, SlopeTan(d) * PlatformEdgeDistance(g, p.platform_size)};
    case TerrainType::kSlopeDown:
      return {-SlopeTan(d) * PlatformEdgeDistance(g, p.platform_size), 0.0};
    case TerrainType::kStairsUp:
      return {0.0, NumSteps(g, p.platform_size) * StepHeight(d)};
    case TerrainType::kStairsDown:
      return {-NumSteps(g, p.platform_size) * StepHeight(d), 0.0};
    case TerrainType::kSteppingStones:
      return {-kPitDepth, 0.0};
    case TerrainType::kObstacles:
      return {-ObstacleHeight(d), ObstacleHeight(d)};
  }
  throw std::invalid_argument("DocumentedBounds: invalid TerrainType value " +
                              std::to_string(static_cast<int>(type)));
}

Heightfield Flat(const GeneratorParams& p) {
  const TileGrid g = MakeGrid(p);
  return SmoothTile(g, [](int, int) { return 0.0; });
}

Heightfield RandomRough(const GeneratorParams& p) {
  const TileGrid g = MakeGrid(p);
  const double a = kRoughAmplitude * p.difficulty;
  SplitMix64 rng(p.seed);
  // Vertices are visited in storage order, so vertex k takes the k-th draw of the stream.
  return SmoothTile(g, [&](int, int) { return a * (2.0 * rng.Unit() - 1.0); });
}

Heightfield PerlinHills(const GeneratorParams& p) {
  const TileGrid g = MakeGrid(p);
  constexpr double kWavelength[3] = {4.0, 2.0, 1.0};  // [m]
  constexpr double kWeight[3] = {1.0, 0.5, 0.25};
  constexpr double kNoiseBound = 0.70710678118654752440;  // max |Perlin| for unit gradients
  constexpr double kWeightSum = 1.75;
  const double amplitude = kHillsAmplitude * p.difficulty;
  std::uint64_t octave_seed[3];
  for (int o = 0; o < 3; ++o) octave_seed[o] = HashKeys(p.seed, static_cast<std::uint64_t>(o));
  return SmoothTile(g, [&](int i, int j) {
    double sum = 0.0;
    for (int o = 0; o < 3; ++o) {
      sum += kWeight[o] *
             Perlin(octave_seed[o], i * g.cell / kWavelength[o], j * g.cell / kWavelength[o]);
    }
    return amplitude * sum / (kNoiseBound * kWeightSum);
  });
}

Heightfield PyramidSlope(const GeneratorParams& p, bool up) {
  const TileGrid g = MakeGrid(p);
  const double slope = (up ? 1.0 : -1.0) * SlopeTan(p.difficulty);
  const double e_max = PlatformEdgeDistance(g, p.platform_size);
  // h = slope * min(e, e_max), e = distance to the nearest tile edge, in whole cells for
  // exactness on the grid.
  return SmoothTile(g, [&](int i, int j) {
    const int e_cells = std::min(std::min(i, g.ncx - i), std::min(j, g.ncy - j));
    return slope * std::min(e_cells * g.cell, e_max);
  });
}

Heightfield PyramidStairs(const GeneratorParams& p, bool up) {
  const TileGrid g = MakeGrid(p);
  const double step = (up ? 1.0 : -1.0) * StepHeight(p.difficulty);
  const int num_steps = NumSteps(g, p.platform_size);
  std::vector<double> tops(static_cast<std::size_t>(g.ncx) * g.ncy);
  for (int j = 0; j < g.ncy; ++j) {
    for (int i = 0; i < g.ncx; ++i) {
      // Distance of the cell centre to the nearest edge; ring k = floor(e / step width).
      const int e_cells = std::min(std::min(i, g.ncx - 1 - i), std::min(j, g.ncy - 1 - j));
      const double e = (e_cells + 0.5) * g.cell;
      const int ring = std::min(static_cast<int>(std::floor(e / kStepWidth)), num_steps);
      tops[static_cast<std::size_t>(j) * g.ncx + i] = ring * step;
    }
  }
  return BlockyTile(g, tops);
}

Heightfield SteppingStones(const GeneratorParams& p) {
  const TileGrid g = MakeGrid(p);
  const double d = p.difficulty;
  const int stone = std::max(1L, std::lround((kStoneSizeMax - kStoneSizeRange * d) / g.cell));
  const int gap = std::max(1L, std::lround((kStoneGapMin + kStoneGapRange * d) / g.cell));
  const int pitch = stone + gap;
  SplitMix64 rng(p.seed);
  const int phase_x = rng.Below(pitch);
  const int phase_y = rng.Below(pitch);
  std::vector<double> tops(static_cast<std::size_t>(g.ncx) * g.ncy);
  for (int j = 0; j < g.ncy; ++j) {
    for (int i = 0; i < g.ncx; ++i) {
      const bool on_stone = (i + phase_x) % pitch < stone && (j + phase_y) % pitch < stone;
      const bool solid = on_stone || InPlatform(g, i, j, p.platform_size);
      tops[static_cast<std::size_t>(j) * g.ncx + i] = solid ? 0.0 : -kPitDepth;
    }
  }
  return BlockyTile(g, tops);
}

Heightfield DiscreteObstacles(const GeneratorParams& p) {
  const TileGrid g = MakeGrid(p);
  const double h_max = ObstacleHeight(p.difficulty);
  const int count = static_cast<int>(std::lround(kObstaclesPerArea * g.lx() * g.ly()));
  SplitMix64 rng(p.seed);
  std::vector<double> tops(static_cast<std::size_t>(g.ncx) * g.ncy, 0.0);
  const auto side_cells = [&](int n_cells) {
    const long s = std::lround(rng.Uniform(kObstacleSideMin, kObstacleSideMax) / g.cell);
    return static_cast<int>(std::clamp(s, 1L, static_cast<long>(n_cells)));
  };
  for (int r = 0; r < count; ++r) {
    const int w = side_cells(g.ncx);
    const int h = side_cells(g.ncy);
    const int i0 = rng.Below(g.ncx - w + 1);
    const int j0 = rng.Below(g.ncy - h + 1);
    const double magnitude = rng.Uniform(0.5 * h_max, h_max);
    const double top = (rng.Next() & 1u) ? magnitude : -magnitude;
    for (int j = j0; j < j0 + h; ++j) {
      for (int i = i0; i < i0 + w; ++i) tops[static_cast<std::size_t>(j) * g.ncx + i] = top;
    }
  }
  for (int j = 0; j < g.ncy; ++j) {
    for (int i = 0; i < g.ncx; ++i) {
      if (InPlatform(g, i, j, p.platform_size)) tops[static_cast<std::size_t>(j) * g.ncx + i] = 0;
    }
  }
  return BlockyTile(g, tops);
}

Heightfield Generate(TerrainType type, const GeneratorParams& p) {
  switch (type) {
    case TerrainType::kFlat:
      return Flat(p);
    case TerrainType::kRough:
      return RandomRough(p);
    case TerrainType::kHills:
      return PerlinHills(p);
    case TerrainType::kSlopeUp:
      return PyramidSlope(p, /*up=*/true);
    case TerrainType::kSlopeDown:
      return PyramidSlope(p, /*up=*/false);
    case TerrainType::kStairsUp:
      return PyramidStairs(p, /*up=*/true);
    case TerrainType::kStairsDown:
      return PyramidStairs(p, /*up=*/false);
    case TerrainType::kSteppingStones:
      return SteppingStones(p);
    case TerrainType::kObstacles:
      return DiscreteObstacles(p);
  }
  throw std::invalid_argument("Generate: invalid TerrainType value " +
                              std::to_string(static_cast<int>(type)));
}

}  // namespace springbok::terrains
