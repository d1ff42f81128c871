#include "terrains/curriculum.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "terrains/random.h"

namespace springbok::terrains {
namespace {

[[noreturn]] void Fail(const char* key, const std::string& value, const std::string& rule) {
  throw std::invalid_argument(std::string("curriculum: ") + key + "=" + value + " " + rule);
}

// Checks the configuration; the tile generators check cell size and platform themselves.
CurriculumParams Validated(CurriculumParams p) {
  if (p.num_rows < 1) Fail("num_rows", std::to_string(p.num_rows), "must be >= 1");
  if (p.columns.empty()) Fail("columns", "[]", "must name at least one terrain type");
  if (!(p.cell_size > 0.0) || !std::isfinite(p.cell_size)) {
    Fail("cell_size", std::to_string(p.cell_size), "must be finite and > 0");
  }
  if (!std::isfinite(p.tile_size) || !(p.tile_size >= 2.0 * p.cell_size)) {
    Fail("tile_size", std::to_string(p.tile_size), "must be finite and at least 2 cells");
  }
  if (!(p.border >= 0.0) || !std::isfinite(p.border)) {
    Fail("border", std::to_string(p.border), "must be finite and >= 0");
  }
  // The grid's vertex count, in doubles (a typo in a size must not overflow or exhaust memory).
  const double tile = std::round(p.tile_size / p.cell_size),
               border = std::round(p.border / p.cell_size);
  const double vertices = (static_cast<double>(p.columns.size()) * tile + 2.0 * border + 1.0) *
                          (static_cast<double>(p.num_rows) * tile + 2.0 * border + 1.0);
  if (!(vertices <= kMaxHeightfieldVertices)) {
    Fail("tile_size", std::to_string(p.tile_size),
         "with cell_size " + std::to_string(p.cell_size) + ", border " + std::to_string(p.border) +
             " and " + std::to_string(p.num_rows) + " x " + std::to_string(p.columns.size()) +
             " tiles gives " + std::to_string(vertices) + " heightfield vertices, more than " +
             std::to_string(kMaxHeightfieldVertices));
  }
  if (p.max_init_row < 0) Fail("max_init_row", std::to_string(p.max_init_row), "must be >= 0");
  p.max_init_row = std::min(p.max_init_row, p.num_rows - 1);
  if (p.min_init_row < 0 || p.min_init_row > p.max_init_row) {
    Fail("min_init_row", std::to_string(p.min_init_row),
         "must be in [0, max_init_row] (max_init_row is clamped to num_rows - 1)");
  }
  return p;
}

// Last key of HashKeys per use, so that tile seeds and row draws are independent streams.
constexpr std::uint64_t kTileSeedKey = 0;
constexpr std::uint64_t kRandomRowKey = 1;
constexpr std::uint64_t kInitialRowKey = 2;

int Cells(double length, double cell) { return static_cast<int>(std::lround(length / cell)); }

}  // namespace

Curriculum::Curriculum(CurriculumParams params)
    : params_(Validated(std::move(params))),
      tile_cells_(Cells(params_.tile_size, params_.cell_size)),
      border_cells_(Cells(params_.border, params_.cell_size)),
      world_(BuildWorld(params_, tile_cells_, border_cells_)) {}

Heightfield Curriculum::BuildWorld(const CurriculumParams& p, int tile_cells, int border_cells) {
  const int rows = p.num_rows;
  const int cols = static_cast<int>(p.columns.size());
  // World vertex counts: margin, rows (cols) tiles of tile_cells cells, margin, plus one.
  const int nx = 2 * border_cells + rows * tile_cells + 1;
  const int ny = 2 * border_cells + cols * tile_cells + 1;
  std::vector<double> heights(static_cast<std::size_t>(nx) * ny, 0.0);
  std::vector<Interpolation> modes(static_cast<std::size_t>(nx - 1) * (ny - 1),
                                   Interpolation::kSmooth);
  GeneratorParams gp;
  gp.size_x = tile_cells * p.cell_size;
  gp.size_y = gp.size_x;
  gp.cell_size = p.cell_size;
  gp.platform_size = p.platform_size;
  // Ascending order: a later (larger-index) tile overwrites the shared vertex line.
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      gp.difficulty = rows == 1 ? 0.0 : static_cast<double>(r) / (rows - 1);
      gp.seed = HashKeys(p.seed, static_cast<std::uint64_t>(r), static_cast<std::uint64_t>(c),
                         kTileSeedKey);
      const Heightfield tile = Generate(p.columns[static_cast<std::size_t>(c)], gp);
      const int i0 = border_cells + r * tile_cells;
      const int j0 = border_cells + c * tile_cells;
      for (int b = 0; b <= tile_cells; ++b) {
        for (int a = 0; a <= tile_cells; ++a) {
          heights[static_cast<std::size_t>(j0 + b) * nx + i0 + a] = tile.VertexHeight(a, b);
        }
      }
      for (int b = 0; b < tile_cells; ++b) {
        for (int a = 0; a < tile_cells; ++a) {
          modes[static_cast<std::size_t>(j0 + b) * (nx - 1) + i0 + a] = tile.CellMode(a, b);
        }
      }
    }
  }
  const double border = border_cells * p.cell_size;
  return Heightfield(nx, ny, p.cell_size, Eigen::Vector2d(-border, -border), std::move(heights),
                     std::move(modes));
}

double Curriculum::Difficulty(int row) const {
  return num_rows() == 1 ? 0.0 : static_cast<double>(row) / (num_rows() - 1);
}

Eigen::Vector3d Curriculum::TileCentre(const Tile& tile) const {
  if (tile.row < 0 || tile.row >= num_rows() || tile.col < 0 || tile.col >= num_cols()) {
    throw std::out_of_range("curriculum: tile (" + std::to_string(tile.row) + ", " +
                            std::to_string(tile.col) + ") is outside the " +
                            std::to_string(num_rows()) + " x " + std::to_string(num_cols()) +
                            " grid");
  }
  const double x = (tile.row + 0.5) * tile_side();
  const double y = (tile.col + 0.5) * tile_side();
  return {x, y, world_.Height(x, y)};
}

Tile Curriculum::InitialTile(int env) const {
  const auto key = static_cast<std::uint64_t>(env);
  const auto span = static_cast<std::uint64_t>(params_.max_init_row - params_.min_init_row + 1);
  return {params_.min_init_row +
              static_cast<int>(HashKeys(params_.seed, key, 0, kInitialRowKey) % span),
          env % num_cols()};
}

Tile Curriculum::NextTile(const Tile& current, const Travel& travel, int env,
                          std::uint64_t episode) const {
  const bool move_up = travel.off_platform > 0.5 * tile_side();
  const bool move_down = !move_up && travel.path < 0.5 * travel.commanded;
  int row = std::min(current.row, num_rows() - 1) + (move_up ? 1 : 0) - (move_down ? 1 : 0);
  if (row >= num_rows()) {
    // Solved the top row: a random row, so every level keeps being visited (legged_gym).
    const std::uint64_t bits =
        HashKeys(params_.seed, static_cast<std::uint64_t>(env), episode, kRandomRowKey);
    row = static_cast<int>(bits % static_cast<std::uint64_t>(num_rows()));
  }
  return {std::max(row, 0), current.col};
}

}  // namespace springbok::terrains
