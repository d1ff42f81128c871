// Seeded, deterministic procedural terrain tiles (after legged_gym's terrain_utils).
//
// Every generator returns a tile covering [0, Lx] x [0, Ly] in its own frame (vertex (0, 0) at
// the origin; place it with the Heightfield origin or by copying it into a world grid), with
// Lx = round(size_x / cell_size) * cell_size. The same parameters give the same bits on every
// platform: randomness comes from a SplitMix64 stream seeded with `seed` (terrains/random.h),
// never from a global generator or a standard distribution. Smooth terrains sample the shape at
// the grid vertices; blocky terrains sample it at the cell centres.
//
// Difficulty d in [0, 1] maps to the parameters below (legged_gym-like numbers; h in metres):
//
//   type             mode    parameters at difficulty d                   heights within
//   flat             smooth  -                                            h = 0
//   rough            smooth  i.i.d. uniform per vertex, amplitude a=0.05d [-a, a]
//   hills            smooth  3-octave Perlin fBm, wavelengths 4/2/1 m,    [-A, A]
//                            amplitude A = 0.4 d
//   slope_up/_down   smooth  pyramid of four planes, angle 25 deg * d,    up [0, H], down [-H, 0]
//                            flat top of side platform_size,
//                            H = tan(angle) (min(Lx, Ly) - platform) / 2
//   stairs_up/_down  blocky  pyramid of square rings, step width 0.3 m,   up [0, H], down [-H, 0]
//                            step height s = 0.05 + 0.15 d, N steps until
//                            the platform, H = N s
//   stepping_stones  blocky  square stones of side 1.0 - 0.75 d m, gaps   [-1, 0]
//                            0.05 + 0.20 d m (both rounded to whole cells,
//                            gap >= 1 cell), lattice phase random; stones
//                            and platform at 0, pits at -pit depth 1 m
//   obstacles        blocky  round(20 Lx Ly / 64 m^2) random rectangles,  [-hmax, hmax]
//                            sides in [1, 2] m, heights +-[hmax/2, hmax],
//                            hmax = 0.05 + 0.20 d; platform at 0
//
// "up" pyramids rise towards the tile centre (a robot spawned at the centre walks down), "down"
// pyramids sink towards it (the robot climbs out). Seed-independent: flat, slopes, stairs.

#pragma once

#include <array>
#include <cstdint>
#include <string_view>

#include "terrains/heightfield.h"

namespace springbok::terrains {

/// The procedural terrain types, in curriculum column order.
enum class TerrainType : std::uint8_t {
  kFlat,
  kRough,
  kHills,
  kSlopeUp,
  kSlopeDown,
  kStairsUp,
  kStairsDown,
  kSteppingStones,
  kObstacles,
};

/// Every TerrainType, in enum order.
inline constexpr std::array<TerrainType, 9> kAllTerrainTypes = {
    TerrainType::kFlat,       TerrainType::kRough,          TerrainType::kHills,
    TerrainType::kSlopeUp,    TerrainType::kSlopeDown,      TerrainType::kStairsUp,
    TerrainType::kStairsDown, TerrainType::kSteppingStones, TerrainType::kObstacles};

/// The snake_case name of a type ("flat", "rough", "hills", "slope_up", "slope_down",
/// "stairs_up", "stairs_down", "stepping_stones", "obstacles").
std::string_view TerrainTypeName(TerrainType type);

/// The type with that name; throws std::invalid_argument listing the valid names.
TerrainType ParseTerrainType(std::string_view name);

/// Inputs shared by every generator.
struct GeneratorParams {
  double size_x = 8.0;         ///< tile side along x [m]
  double size_y = 8.0;         ///< tile side along y [m]
  double cell_size = 0.1;      ///< grid spacing [m] (legged_gym horizontal_scale)
  double difficulty = 0.0;     ///< in [0, 1], mapped per type as in the table above
  double platform_size = 2.0;  ///< side of the flat spawn square at the tile centre [m]
  std::uint64_t seed = 0;      ///< random seed
};

/// Closed interval of heights [m].
struct HeightRange {
  double min = 0.0;
  double max = 0.0;
};

/// Throws std::invalid_argument naming the field and value unless: sizes and cell size finite
/// and > 0, each side at least 2 cells, difficulty in [0, 1], platform_size >= 0.
void ValidateParams(const GeneratorParams& params);

/// The documented bounds of a type's heights for these parameters (the table above). Stairs
/// attain theirs; slopes do when (min(Lx, Ly) - platform_size) / 2 is a whole number of cells.
HeightRange DocumentedBounds(TerrainType type, const GeneratorParams& params);

/// All heights zero.
Heightfield Flat(const GeneratorParams& params);

/// I.i.d. uniform heights in [-a, a), a = 0.05 d [m], one per vertex; d = 0 is flat.
Heightfield RandomRough(const GeneratorParams& params);

/// Perlin gradient-noise fBm (Perlin, SIGGRAPH 2002, quintic fade, 8 unit gradients), octaves of
/// wavelength 4, 2, 1 m and weights 1, 1/2, 1/4, normalised so that |h| <= A = 0.4 d [m].
Heightfield PerlinHills(const GeneratorParams& params);

/// Pyramid of four planes at angle 25 deg * d to the horizontal with a flat top of side
/// platform_size at the centre; `up` rises towards the centre, otherwise it sinks.
Heightfield PyramidSlope(const GeneratorParams& params, bool up);

/// Pyramid stairs: square rings 0.3 m wide, each one step s = 0.05 + 0.15 d [m] higher (`up`)
/// or lower than the next ring outwards, until the central platform; the outer ring is at 0.
Heightfield PyramidStairs(const GeneratorParams& params, bool up);

/// Stepping stones on a square lattice over a pit of depth 1 m, with the central platform.
Heightfield SteppingStones(const GeneratorParams& params);

/// Random rectangular blocks of random height on flat ground, with the central platform clear.
Heightfield DiscreteObstacles(const GeneratorParams& params);

/// Dispatches to the generator of `type` (slope/stairs up and down by type).
Heightfield Generate(TerrainType type, const GeneratorParams& params);

}  // namespace springbok::terrains

