// A heightfield: a regular grid of terrain heights z(x, y) in the world frame W (z up).
//
// Layout. Heights live on the nx x ny grid *vertices*. Vertex (i, j) is at world position
//   p_WV(i, j) = origin + cell_size * (i, j),   0 <= i < nx, 0 <= j < ny,
// so `origin` is the world (x, y) of the grid corner vertex (0, 0), and the grid covers the
// rectangle [origin.x, origin.x + (nx-1) cell_size] x [origin.y, origin.y + (ny-1) cell_size].
// Heights are stored row-major with x fastest: heights[j * nx + i].
//
// Cells. Cell (i, j), 0 <= i < nx-1, 0 <= j < ny-1, is the square between vertices (i, j) and
// (i+1, j+1). Each cell has its own interpolation mode:
//   - kSmooth: bilinear between its four corner vertices (hills, rough ground);
//   - kBlocky: a flat-topped column at height VertexHeight(i, j) (its low corner vertex), with
//     vertical walls to neighbours of a different height (stairs, stones, obstacles).
// A point on a shared cell edge belongs to the cell with the larger index (floor rule), the same
// rule everywhere (Height, Normal, MaxHeight, CellAt).
//
// Out of range. Points outside the grid are clamped to it, so the border continues the edge
// value; non-finite coordinates clamp to the low edge. Queries never read out of bounds and never
// allocate. The object is immutable after construction and safe to share between threads.

#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

namespace springbok::terrains {

/// The most vertices a generated heightfield or curriculum grid may have (2^27: about 1.2 GB of
/// heights and modes), so that a mistyped size is an error rather than an allocation failure.
inline constexpr double kMaxHeightfieldVertices = 134217728.0;

/// How a cell's surface is interpolated from the grid heights.
enum class Interpolation : std::uint8_t {
  kSmooth = 0,  ///< bilinear between the cell's four corner vertices
  kBlocky = 1,  ///< flat top at the low-corner vertex height, vertical walls
};

/// A point located in the grid: its cell and its local coordinates in that cell.
struct CellCoord {
  int i = 0;               ///< cell index along x, in [0, nx-2]
  int j = 0;               ///< cell index along y, in [0, ny-2]
  double fx = 0.0;         ///< local x in [0, 1]: (x - x_i) / cell_size after clamping
  double fy = 0.0;         ///< local y in [0, 1]
  bool clamped_x = false;  ///< true if x was outside the grid (height then constant in x)
  bool clamped_y = false;  ///< true if y was outside the grid
};

class Heightfield {
 public:
  /// A grid of nx x ny vertices (nx, ny >= 2) spaced `cell_size` metres apart, vertex (0, 0) at
  /// world (origin.x, origin.y) [m]. `heights` has nx * ny finite entries [m], x fastest. Every
  /// cell uses `mode`. Throws std::invalid_argument naming the bad argument and value.
  Heightfield(int nx, int ny, double cell_size, const Eigen::Vector2d& origin,
              std::vector<double> heights, Interpolation mode);

  /// As above with one mode per cell: `cell_modes` has (nx-1) * (ny-1) entries, x fastest.
  Heightfield(int nx, int ny, double cell_size, const Eigen::Vector2d& origin,
              std::vector<double> heights, std::vector<Interpolation> cell_modes);

  /// Terrain height z [m] at world (x, y) [m].
  double Height(double x, double y) const;

  /// Unit surface normal n_W (z > 0) at world (x, y): (-dz/dx, -dz/dy, 1) / norm for a smooth
  /// cell, (0, 0, 1) for the top face of a blocky cell. Outside the grid the derivative across
  /// the clamped direction is zero.
  Eigen::Vector3d Normal(double x, double y) const;

  /// The maximum terrain height over the closed world rectangle [x_min, x_max] x [y_min, y_max]
  /// [m] (swapped bounds are reordered): never below Height(x, y) at any point of it, and exact,
  /// i.e. the supremum of the surface over the rectangle with each cell taken as a closed square
  /// (where a smooth cell meets a blocky one, the smooth cell's edge counts). Cost O(1) table
  /// look-ups for the fully covered cells plus O(perimeter in cells) for the border cells.
  double MaxHeight(double x_min, double y_min, double x_max, double y_max) const;

  /// The cell that contains world (x, y) [m] (clamped) with the local coordinates in it.
  CellCoord CellAt(double x, double y) const;

  /// Height [m] of vertex (i, j); indices are clamped to the grid, so any int is allowed.
  double VertexHeight(int i, int j) const {
    return heights_[static_cast<std::size_t>(ClampJ(j)) * nx_ + ClampI(i)];
  }

  /// Interpolation mode of cell (i, j); indices are clamped to [0, nx-2] x [0, ny-2].
  Interpolation CellMode(int i, int j) const {
    const int ci = i < 0 ? 0 : (i > nx_ - 2 ? nx_ - 2 : i);
    const int cj = j < 0 ? 0 : (j > ny_ - 2 ? ny_ - 2 : j);
    return modes_[static_cast<std::size_t>(cj) * (nx_ - 1) + ci];
  }

  /// World (x, y) [m] of vertex (i, j) (not clamped: pure arithmetic).
  Eigen::Vector2d VertexPosition(int i, int j) const {
    return origin_ + cell_size_ * Eigen::Vector2d(i, j);
  }

  /// Height [m] of the point at local (fx, fy) in [0, 1]^2 of cell (i, j) (indices clamped to
  /// the cells; fx, fy are used as given). Height(x, y) = CellHeight(CellAt(x, y)).
  double CellHeight(int i, int j, double fx, double fy) const;

  int nx() const { return nx_; }                             ///< vertex count along x
  int ny() const { return ny_; }                             ///< vertex count along y
  int num_cells_x() const { return nx_ - 1; }                ///< cell count along x
  int num_cells_y() const { return ny_ - 1; }                ///< cell count along y
  double cell_size() const { return cell_size_; }            ///< vertex spacing [m]
  const Eigen::Vector2d& origin() const { return origin_; }  ///< world (x, y) of vertex (0, 0)
  /// World (x, y) [m] of the far corner vertex (nx-1, ny-1).
  Eigen::Vector2d far_corner() const { return VertexPosition(nx_ - 1, ny_ - 1); }
  double min_height() const { return min_height_; }  ///< smallest vertex height [m]
  double max_height() const { return max_height_; }  ///< largest vertex height [m]
  /// Whether every cell is smooth: the surface is then continuous (no vertical walls anywhere,
  /// also past the border), a single bilinear patch per cell.
  bool all_smooth() const { return all_smooth_; }
  /// All vertex heights [m], nx * ny, x fastest.
  std::span<const double> heights() const { return heights_; }
  /// All cell modes, (nx-1) * (ny-1), x fastest.
  std::span<const Interpolation> cell_modes() const { return modes_; }

 private:
  int ClampI(int i) const { return i < 0 ? 0 : (i >= nx_ ? nx_ - 1 : i); }
  int ClampJ(int j) const { return j < 0 ? 0 : (j >= ny_ ? ny_ - 1 : j); }
  // Maximum of the cell surface over its local sub-rectangle [fx0, fx1] x [fy0, fy1].
  double CellMaxOver(int i, int j, double fx0, double fx1, double fy0, double fy1) const;
  // Maximum of the whole-cell maxima over cells [i0, i1] x [j0, j1] (inclusive, non-empty).
  double TableMax(int i0, int i1, int j0, int j1) const;
  void BuildMaxTable();

  int nx_;
  int ny_;
  double cell_size_;
  double inv_cell_size_;
  Eigen::Vector2d origin_;
  std::vector<double> heights_;       // (nx x ny), x fastest
  std::vector<Interpolation> modes_;  // ((nx-1) x (ny-1)), x fastest
  double min_height_ = 0.0;
  double max_height_ = 0.0;
  bool all_smooth_ = true;
  // Square sparse table of whole-cell maxima: level k, entry (i, j) is the maximum over cells
  // [i, i + 2^k) x [j, j + 2^k); levels are stacked, each (nx-1) x (ny-1), x fastest.
  int num_levels_ = 0;
  std::vector<double> max_table_;
};

}  // namespace springbok::terrains
