// Dense factorisations of small square systems (n up to a compile-time capacity N) in fixed
// storage: LU with partial pivoting and Cholesky, each factored once and solved for any number of
// right-hand sides. The leg groups' mode solves (engine/contact_solver.cc) are 1 to 11
// unknowns, mostly 2 to 6, and Eigen's PartialPivLU and LLT on a dynamic matrix of that capacity
// spent more on their set-up (permutation objects, blocked-kernel dispatch) than on the
// arithmetic. Private to engine/.
#pragma once

#include <array>
#include <cmath>
#include <type_traits>
#include <utility>

namespace springbok::engine {

/// P A = L U by Gaussian elimination with partial pivoting (LAPACK getrf's order: the row
/// interchanges move whole rows, multipliers included). Set n and A's leading n x n block, then
/// Factor(); A then holds L (strictly below the diagonal, unit diagonal implied) and U.
template <int N>
class SmallLu {
 public:
  int n = 0;
  std::array<std::array<double, N>, N> A;

  /// False if a pivot is zero or not a number (the matrix is singular to working precision or
  /// holds a NaN); the factors are then unusable.
  bool Factor() {
    return WithSize([this](auto m) { return FactorOf(m); });
  }

  /// x = A^-1 b in place (the first n entries of *b); false if x is not finite.
  bool Solve(std::array<double, N>* b) const {
    return WithSize([this, b](auto m) { return SolveOf(m, b); });
  }

 private:
  // The leg groups' most frequent sizes (two or three sliding cones, no held rows: n = 2, 3)
  // with the size a compile-time constant, so that the loops unroll: the same operations in the
  // same order as for a run-time size, so the same bits. With the run-time loops (and whole
  // 11-entry rows swapped) the LU was 2 % of the rough probe's instructions.
  template <typename F>
  bool WithSize(F&& f) const {
    switch (n) {
      case 2:
        return f(std::integral_constant<int, 2>{});
      case 3:
        return f(std::integral_constant<int, 3>{});
      default:
        return f(n);
    }
  }

  template <typename Size>
  bool FactorOf(Size size) {
    const int m = size;
    for (int k = 0; k < m; ++k) {
      int p = k;
      for (int r = k + 1; r < m; ++r) {
        if (std::abs(A[r][k]) > std::abs(A[p][k])) p = r;
      }
      pivot_[k] = p;
      if (!(std::abs(A[p][k]) > 0.0)) return false;
      if (p != k) {
        for (int c = 0; c < m; ++c) std::swap(A[p][c], A[k][c]);
      }
      const double inv_pivot = 1.0 / A[k][k];
      for (int r = k + 1; r < m; ++r) {
        const double f = A[r][k] * inv_pivot;
        A[r][k] = f;
        for (int c = k + 1; c < m; ++c) A[r][c] -= f * A[k][c];
      }
    }
    return true;
  }

  template <typename Size>
  bool SolveOf(Size size, std::array<double, N>* b) const {
    const int m = size;
    std::array<double, N>& x = *b;
    // All the interchanges first: the multipliers were moved with their rows.
    for (int k = 0; k < m; ++k) std::swap(x[k], x[pivot_[k]]);
    for (int k = 0; k < m; ++k) {
      for (int r = k + 1; r < m; ++r) x[r] -= A[r][k] * x[k];
    }
    bool finite = true;
    for (int k = m - 1; k >= 0; --k) {
      double sum = x[k];
      for (int c = k + 1; c < m; ++c) sum -= A[k][c] * x[c];
      x[k] = sum / A[k][k];
      finite = finite && std::isfinite(x[k]);
    }
    return finite;
  }

 private:
  std::array<int, N> pivot_;
};

/// A = L L^T for a symmetric positive-definite A (its lower triangle is read). Set n and A's
/// leading n x n block, then Factor(); A's lower triangle then holds L.
template <int N>
class SmallCholesky {
 public:
  int n = 0;
  std::array<std::array<double, N>, N> A;

  /// False if A is not positive definite to working precision (a pivot <= 0 or not a number).
  bool Factor() {
    for (int c = 0; c < n; ++c) {
      double d = A[c][c];
      for (int k = 0; k < c; ++k) d -= A[c][k] * A[c][k];
      if (!(d > 0.0)) return false;
      A[c][c] = std::sqrt(d);
      const double inv = 1.0 / A[c][c];
      for (int r = c + 1; r < n; ++r) {
        double s = A[r][c];
        for (int k = 0; k < c; ++k) s -= A[r][k] * A[c][k];
        A[r][c] = s * inv;
      }
    }
    return true;
  }

  /// x = A^-1 b in place (the first n entries of *b).
  void Solve(std::array<double, N>* b) const {
    std::array<double, N>& x = *b;
    for (int r = 0; r < n; ++r) {
      double s = x[r];
      for (int k = 0; k < r; ++k) s -= A[r][k] * x[k];
      x[r] = s / A[r][r];
    }
    for (int r = n - 1; r >= 0; --r) {
      double s = x[r];
      for (int k = r + 1; k < n; ++k) s -= A[k][r] * x[k];
      x[r] = s / A[r][r];
    }
  }
};

}  // namespace springbok::engine
