#include "terrains/heightfield.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

namespace springbok::terrains {
namespace {

// Levels of the sparse table: squares up to 2^(kMaxLevels-1) = 32 cells on a side. Larger
// rectangles tile themselves with several 32-cell squares; capping bounds the memory at
// kMaxLevels doubles per cell (a 800 x 560-cell curriculum world: 21 MB).
constexpr int kMaxLevels = 6;

int FloorLog2(int n) { return static_cast<int>(std::bit_width(static_cast<unsigned>(n))) - 1; }

// Grid coordinate u = (w - w0) / cell of a world coordinate, clamped to [0, n_vertices - 1].
// NaN maps to 0. Sets *clamped if w was outside the grid (or not a number).
double GridCoord(double w, double w0, double cell, int n_vertices, bool* clamped) {
  const double u = (w - w0) / cell;
  const double u_max = n_vertices - 1;
  if (!(u >= 0.0)) {
    *clamped = true;
    return 0.0;
  }
  if (u > u_max) {
    *clamped = true;
    return u_max;
  }
  *clamped = false;
  return u;
}

// The cell index of a clamped grid coordinate: floor(u), with the far edge in the last cell.
int CellOf(double u, int n_vertices) { return std::min(static_cast<int>(u), n_vertices - 2); }

// (1 - t) a + t b: exact at t = 0 and t = 1, so neighbouring cells agree bit for bit on a shared
// vertex and edge.
double Lerp(double a, double b, double t) { return (1.0 - t) * a + t * b; }

}  // namespace

Heightfield::Heightfield(int nx, int ny, double cell_size, const Eigen::Vector2d& origin,
                         std::vector<double> heights, Interpolation mode)
    : Heightfield(nx, ny, cell_size, origin, std::move(heights),
                  std::vector<Interpolation>(
                      nx >= 2 && ny >= 2 ? static_cast<std::size_t>(nx - 1) * (ny - 1) : 0, mode)) {
}

Heightfield::Heightfield(int nx, int ny, double cell_size, const Eigen::Vector2d& origin,
                         std::vector<double> heights, std::vector<Interpolation> cell_modes)
    : nx_(nx),
      ny_(ny),
      cell_size_(cell_size),
      inv_cell_size_(1.0 / cell_size),
      origin_(origin),
      heights_(std::move(heights)),
      modes_(std::move(cell_modes)) {
  if (nx < 2 || ny < 2) {
    throw std::invalid_argument("Heightfield: nx and ny must be >= 2, got nx=" +
                                std::to_string(nx) + " ny=" + std::to_string(ny));
  }
  if (!(cell_size > 0.0) || !std::isfinite(cell_size)) {
    throw std::invalid_argument("Heightfield: cell_size must be finite and > 0, got " +
                                std::to_string(cell_size));
  }
  if (!origin.allFinite()) {
    throw std::invalid_argument("Heightfield: origin must be finite");
  }
  const std::size_t num_vertices = static_cast<std::size_t>(nx) * ny;
  if (heights_.size() != num_vertices) {
    throw std::invalid_argument("Heightfield: heights has " + std::to_string(heights_.size()) +
                                " entries, expected nx*ny=" + std::to_string(num_vertices));
  }
  const std::size_t num_cells = static_cast<std::size_t>(nx - 1) * (ny - 1);
  if (modes_.size() != num_cells) {
    throw std::invalid_argument("Heightfield: cell_modes has " + std::to_string(modes_.size()) +
                                " entries, expected (nx-1)*(ny-1)=" + std::to_string(num_cells));
  }
  for (std::size_t k = 0; k < num_vertices; ++k) {
    if (!std::isfinite(heights_[k])) {
      throw std::invalid_argument("Heightfield: heights[" + std::to_string(k) +
                                  "] is not finite: " + std::to_string(heights_[k]));
    }
  }
  const auto [lo, hi] = std::minmax_element(heights_.begin(), heights_.end());
  min_height_ = *lo;
  max_height_ = *hi;
  all_smooth_ = std::find(modes_.begin(), modes_.end(), Interpolation::kBlocky) == modes_.end();
  BuildMaxTable();
}

CellCoord Heightfield::CellAt(double x, double y) const {
  CellCoord c;
  const double u = GridCoord(x, origin_.x(), cell_size_, nx_, &c.clamped_x);
  const double v = GridCoord(y, origin_.y(), cell_size_, ny_, &c.clamped_y);
  c.i = CellOf(u, nx_);
  c.j = CellOf(v, ny_);
  c.fx = u - c.i;
  c.fy = v - c.j;
  return c;
}

double Heightfield::CellHeight(int i, int j, double fx, double fy) const {
  i = std::clamp(i, 0, nx_ - 2);
  j = std::clamp(j, 0, ny_ - 2);
  const double* h = &heights_[static_cast<std::size_t>(j) * nx_ + i];
  if (modes_[static_cast<std::size_t>(j) * (nx_ - 1) + i] == Interpolation::kBlocky) return h[0];
  // Bilinear: z = (1-fy) [(1-fx) h00 + fx h10] + fy [(1-fx) h01 + fx h11].
  const double z0 = Lerp(h[0], h[1], fx);
  const double z1 = Lerp(h[nx_], h[nx_ + 1], fx);
  return Lerp(z0, z1, fy);
}

double Heightfield::Height(double x, double y) const {
  const CellCoord c = CellAt(x, y);
  return CellHeight(c.i, c.j, c.fx, c.fy);
}

Eigen::Vector3d Heightfield::Normal(double x, double y) const {
  const CellCoord c = CellAt(x, y);
  if (CellMode(c.i, c.j) == Interpolation::kBlocky) return Eigen::Vector3d::UnitZ();
  const double* h = &heights_[static_cast<std::size_t>(c.j) * nx_ + c.i];
  const double h00 = h[0], h10 = h[1], h01 = h[nx_], h11 = h[nx_ + 1];
  // Gradient of the bilinear patch; zero across a clamped direction (the edge continues).
  const double dzdx =
      c.clamped_x ? 0.0 : ((h10 - h00) * (1.0 - c.fy) + (h11 - h01) * c.fy) * inv_cell_size_;
  const double dzdy =
      c.clamped_y ? 0.0 : ((h01 - h00) * (1.0 - c.fx) + (h11 - h10) * c.fx) * inv_cell_size_;
  return Eigen::Vector3d(-dzdx, -dzdy, 1.0).normalized();
}

double Heightfield::CellMaxOver(int i, int j, double fx0, double fx1, double fy0,
                                double fy1) const {
  if (modes_[static_cast<std::size_t>(j) * (nx_ - 1) + i] == Interpolation::kBlocky) {
    return heights_[static_cast<std::size_t>(j) * nx_ + i];
  }
  // A bilinear function is linear along each axis, so its maximum over an axis-aligned
  // rectangle is attained at one of the rectangle's corners. Same operations as CellHeight, so
  // the corner values agree with it bit for bit.
  const double* h = &heights_[static_cast<std::size_t>(j) * nx_ + i];
  const double z00 = Lerp(h[0], h[1], fx0), z10 = Lerp(h[0], h[1], fx1);
  const double z01 = Lerp(h[nx_], h[nx_ + 1], fx0), z11 = Lerp(h[nx_], h[nx_ + 1], fx1);
  return std::max(std::max(Lerp(z00, z01, fy0), Lerp(z00, z01, fy1)),
                  std::max(Lerp(z10, z11, fy0), Lerp(z10, z11, fy1)));
}

void Heightfield::BuildMaxTable() {
  const int ncx = nx_ - 1;
  const int ncy = ny_ - 1;
  const std::size_t level_size = static_cast<std::size_t>(ncx) * ncy;
  num_levels_ = std::min(kMaxLevels, FloorLog2(std::min(ncx, ncy)) + 1);
  max_table_.assign(level_size * num_levels_, 0.0);
  // Level 0: the maximum of each whole cell.
  for (int j = 0; j < ncy; ++j) {
    for (int i = 0; i < ncx; ++i) {
      max_table_[static_cast<std::size_t>(j) * ncx + i] = CellMaxOver(i, j, 0.0, 1.0, 0.0, 1.0);
    }
  }
  // Level k from level k-1: four overlapping-free squares of half the side.
  for (int k = 1; k < num_levels_; ++k) {
    const int half = 1 << (k - 1);
    const int side = 1 << k;
    const double* prev = &max_table_[level_size * (k - 1)];
    double* cur = &max_table_[level_size * k];
    for (int j = 0; j + side <= ncy; ++j) {
      for (int i = 0; i + side <= ncx; ++i) {
        const std::size_t a = static_cast<std::size_t>(j) * ncx + i;
        const std::size_t b = static_cast<std::size_t>(j + half) * ncx + i;
        cur[a] = std::max(std::max(prev[a], prev[a + half]), std::max(prev[b], prev[b + half]));
      }
    }
  }
}

double Heightfield::TableMax(int i0, int i1, int j0, int j1) const {
  const int ncx = nx_ - 1;
  const int w = i1 - i0 + 1;
  const int h = j1 - j0 + 1;
  const int k = std::min(FloorLog2(std::min(w, h)), num_levels_ - 1);
  const int side = 1 << k;
  const double* level = &max_table_[static_cast<std::size_t>(ncx) * (ny_ - 1) * k];
  // Cover the range with squares of `side` cells; the last square of each row and column is
  // shifted back to end at the range's end (overlap is harmless for a maximum).
  double best = -std::numeric_limits<double>::infinity();
  for (int jy = j0;; jy += side) {
    const int js = std::min(jy, j1 - side + 1);
    for (int ix = i0;; ix += side) {
      const int is = std::min(ix, i1 - side + 1);
      best = std::max(best, level[static_cast<std::size_t>(js) * ncx + is]);
      if (is + side > i1) break;
    }
    if (js + side > j1) break;
  }
  return best;
}

double Heightfield::MaxHeight(double x_min, double y_min, double x_max, double y_max) const {
  if (min_height_ == max_height_) return max_height_;  // level everywhere (a flat tile)
  if (x_min > x_max) std::swap(x_min, x_max);
  if (y_min > y_max) std::swap(y_min, y_max);
  // Heights outside the grid repeat the edge, so clamping the rectangle loses nothing.
  bool unused = false;
  const double u0 = GridCoord(x_min, origin_.x(), cell_size_, nx_, &unused);
  const double u1 = std::max(u0, GridCoord(x_max, origin_.x(), cell_size_, nx_, &unused));
  const double v0 = GridCoord(y_min, origin_.y(), cell_size_, ny_, &unused);
  const double v1 = std::max(v0, GridCoord(y_max, origin_.y(), cell_size_, ny_, &unused));
  const int i0 = CellOf(u0, nx_);
  const int i1 = CellOf(u1, nx_);
  const int j0 = CellOf(v0, ny_);
  const int j1 = CellOf(v1, ny_);

  // Cells strictly inside the index range are fully covered: their whole-cell maxima.
  double best = -std::numeric_limits<double>::infinity();
  if (i1 - i0 >= 2 && j1 - j0 >= 2) {
    best = TableMax(i0 + 1, i1 - 1, j0 + 1, j1 - 1);
    // Fast path: if no touched cell rises above the interior (e.g. flat ground), the border
    // cannot either, and the interior maximum is exact.
    if (TableMax(i0, i1, j0, j1) <= best) return best;
  }

  // Border cells are partly covered: the exact maximum over their covered sub-rectangle.
  const auto border_cell = [&](int i, int j) {
    const double fx0 = std::max(u0 - i, 0.0);
    const double fx1 = std::min(u1 - i, 1.0);
    const double fy0 = std::max(v0 - j, 0.0);
    const double fy1 = std::min(v1 - j, 1.0);
    best = std::max(best, CellMaxOver(i, j, fx0, fx1, fy0, fy1));
  };
  for (int i = i0; i <= i1; ++i) {
    border_cell(i, j0);
    if (j1 != j0) border_cell(i, j1);
  }
  for (int j = j0 + 1; j < j1; ++j) {
    border_cell(i0, j);
    if (i1 != i0) border_cell(i1, j);
  }
  return best;
}

}  // namespace springbok::terrains
