// A terrain curriculum grid in the style of legged_gym (Rudin et al., CoRL 2021, Sec. III-B).
//
// Rows are difficulty levels, columns are terrain types. All tiles live in ONE world heightfield
// so that a robot that walks off its tile meets the neighbouring tile, not a cliff:
//
//   world y ^   +--------+--------+--
//           |   | (0, 1) | (1, 1) |      tile (row r, column c) covers
//           |   +--------+--------+--      [r L, (r+1) L] x [c L, (c+1) L]  (world, metres)
//           |   | (0, 0) | (1, 0) |      rows run along x, columns along y,
//           |   +--------+--------+--      L = tile side rounded to whole cells.
//           +-----------------------> x
//
// A flat margin of `border` metres (rounded to cells, height 0) surrounds the tiles, so the
// heightfield's origin is (-border, -border). Each tile is generated with difficulty
// Difficulty(r) and seed HashKeys(seed, r, c, 0); where two tiles meet, the shared vertex line
// takes the values of the tile with the larger index (its first row/column of vertices), so a
// smooth tile's last cells blend continuously into its neighbour. Beyond the margin the edge
// continues.
//
// Promotion rule, applied after each episode of an environment. legged_gym's
// _update_terrain_curriculum measures the straight-line distance from the spawn point, which works
// for its heading commands (robots walk straight). Our commands include a yaw rate held for
// seconds, so a robot that walks well walks a circle and ends near where it started; measured on
// the flat teacher, 77 % of its well-walking episodes ended less than half the commanded distance
// from the spawn point, so that rule demoted good walkers and the curriculum stayed at row 1. We
// measure the path instead (Travel below):
//   - up one row     if the path walked off the spawn platform is longer than L / 2: the robot
//                    covered half a tile's length on this tile's terrain;
//   - else down one  if the whole path is shorter than half the commanded distance |v_cmd_xy| T;
//   - rows clamp at 0; an environment promoted from the top row goes to a uniformly random row in
//     [0, num_rows), drawn from HashKeys(seed, env, episode, 1) so the result does not depend on
//     the order or thread in which environments are updated. The column never changes.

#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "terrains/generators.h"
#include "terrains/heightfield.h"

namespace springbok::terrains {

/// Configuration of the curriculum grid.
struct CurriculumParams {
  int num_rows = 10;  ///< difficulty levels, >= 1
  /// Terrain type of each column, >= 1 entries (default: every type once, in enum order).
  std::vector<TerrainType> columns{kAllTerrainTypes.begin(), kAllTerrainTypes.end()};
  double tile_size = 8.0;      ///< side of a square tile [m]
  double cell_size = 0.1;      ///< grid spacing [m]
  double border = 2.0;         ///< flat margin around all tiles [m], >= 0
  double platform_size = 2.0;  ///< flat spawn square at each tile centre [m]
  int max_init_row = 4;    ///< initial rows are uniform in [min_init_row, max_init_row] (clamped)
  int min_init_row = 0;    ///< (evaluation on one row: min_init_row = max_init_row)
  std::uint64_t seed = 0;  ///< seeds every tile and every random row choice
};

/// How far one episode went, the input of the promotion rule (all horizontal, metres).
struct Travel {
  double off_platform = 0.0;  ///< path length with the base outside the spawn platform square
  double path = 0.0;          ///< whole path length
  double commanded = 0.0;     ///< sum of |v_cmd_xy| dt: the path the commands asked for
};

/// A tile of the grid.
struct Tile {
  int row = 0;  ///< difficulty level, in [0, num_rows)
  int col = 0;  ///< terrain-type column, in [0, num_cols)
  friend bool operator==(const Tile&, const Tile&) = default;
};

class Curriculum {
 public:
  /// Generates every tile and assembles the world heightfield. Throws std::invalid_argument
  /// naming the field and value for a bad configuration.
  explicit Curriculum(CurriculumParams params);

  /// The world heightfield holding all tiles (world frame, see the layout above).
  const Heightfield& world() const { return world_; }
  const CurriculumParams& params() const { return params_; }
  int num_rows() const { return params_.num_rows; }
  int num_cols() const { return static_cast<int>(params_.columns.size()); }
  /// Tile side L [m] after rounding to whole cells.
  double tile_side() const { return tile_cells_ * params_.cell_size; }

  /// Difficulty of a row: row / (num_rows - 1), so the top row is 1 (0 with a single row).
  double Difficulty(int row) const;

  /// Terrain type of a column.
  TerrainType Type(int col) const { return params_.columns.at(static_cast<std::size_t>(col)); }

  /// World position [m] of the tile's centre: x, y and the terrain height there (the spawn
  /// point; add the robot's standing height). Throws std::out_of_range for a tile off the grid.
  Eigen::Vector3d TileCentre(const Tile& tile) const;

  /// The starting tile of environment `env` >= 0: column env mod num_cols, row uniform in
  /// [0, max_init_row] from HashKeys(seed, env, 0, 2).
  Tile InitialTile(int env) const;

  /// The tile for environment `env`'s next episode after one on `current` (rule above).
  /// `episode` is any per-environment episode counter; it only keys the random row.
  Tile NextTile(const Tile& current, const Travel& travel, int env, std::uint64_t episode) const;

  /// True if world point (x, y) is outside the flat spawn square of side platform_size centred on
  /// `spawn` (a tile centre); used to accumulate Travel::off_platform.
  bool OffPlatform(const Eigen::Vector3d& spawn, double x, double y) const {
    return std::max(std::abs(x - spawn.x()), std::abs(y - spawn.y())) > 0.5 * params_.platform_size;
  }

 private:
  static Heightfield BuildWorld(const CurriculumParams& params, int tile_cells, int border_cells);

  CurriculumParams params_;
  int tile_cells_;
  int border_cells_;
  Heightfield world_;
};

}  // namespace springbok::terrains
