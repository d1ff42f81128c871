// Scrambled Sobol points in the unit cube, for initial designs and acquisition candidates.
//
// The sequence is Boost.Random's Sobol generator (Joe-Kuo direction numbers) with a random digital
// shift: every coordinate's 64-bit integer is XOR-ed with a per-dimension random mask drawn from a
// seeded generator. A digital shift keeps the (t, m, s)-net structure of every block of 2^m points,
// removes the point at the origin and makes different seeds give independent low-discrepancy sets.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace springbok::design {

/// A digitally shifted Sobol sequence in [0, 1)^dim. Deterministic for a given (dim, seed).
class ScrambledSobol {
 public:
  /// dim in [1, 1000]; seed selects the digital shift.
  ScrambledSobol(int dim, std::uint64_t seed);

  /// Points index, index + 1, ..., index + count - 1 of the sequence, as columns (dim x count).
  Eigen::MatrixXd Points(std::int64_t index, int count) const;

  int dim() const { return dim_; }

 private:
  int dim_;
  std::vector<std::uint64_t> shift_;  // XOR mask per dimension (dim)
};

}  // namespace springbok::design
