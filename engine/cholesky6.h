// Cholesky factorisation and solve of a 6x6 symmetric positive-definite matrix (ABA's base
// block) with fixed-size loops that the compiler unrolls, where Eigen's LLT<Mat6> runs its
// general unblocked kernel. Private to engine/.
#pragma once

#include <cmath>

#include "engine/spatial.h"

namespace springbok::engine {

/// The lower-triangular L with A = L L^T. Reads only A's lower triangle and leaves L's strict
/// upper triangle unset.
inline Mat6 Cholesky6(const Mat6& A) {
  Mat6 L;
  for (int c = 0; c < 6; ++c) {
    double d = A(c, c);
    for (int k = 0; k < c; ++k) d -= L(c, k) * L(c, k);
    L(c, c) = std::sqrt(d);
    for (int r = c + 1; r < 6; ++r) {
      double s = A(r, c);
      for (int k = 0; k < c; ++k) s -= L(r, k) * L(c, k);
      L(r, c) = s / L(c, c);
    }
  }
  return L;
}

/// x = (L L^T)^-1 b by forward and back substitution; reads only L's lower triangle.
inline Vec6 CholeskySolve6(const Mat6& L, const Vec6& b) {
  Vec6 y;
  for (int r = 0; r < 6; ++r) {
    double s = b[r];
    for (int k = 0; k < r; ++k) s -= L(r, k) * y[k];
    y[r] = s / L(r, r);
  }
  Vec6 x;
  for (int r = 5; r >= 0; --r) {
    double s = y[r];
    for (int k = r + 1; k < 6; ++k) s -= L(k, r) * x[k];
    x[r] = s / L(r, r);
  }
  return x;
}

}  // namespace springbok::engine
