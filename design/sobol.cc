#include "design/sobol.h"

#include <boost/random/sobol.hpp>
#include <random>
#include <stdexcept>
#include <string>

namespace springbok::design {

ScrambledSobol::ScrambledSobol(int dim, std::uint64_t seed) : dim_(dim) {
  if (dim < 1 || dim > 1000) {
    throw std::invalid_argument("ScrambledSobol: dim " + std::to_string(dim) +
                                " is outside [1, 1000]");
  }
  std::mt19937_64 rng(seed);
  shift_.resize(dim);
  for (std::uint64_t& s : shift_) s = rng();
}

Eigen::MatrixXd ScrambledSobol::Points(std::int64_t index, int count) const {
  if (index < 0 || count < 0) {
    throw std::invalid_argument("ScrambledSobol::Points: index " + std::to_string(index) +
                                " and count " + std::to_string(count) + " must be >= 0");
  }
  // 64-bit integers: coordinate = integer / 2^64, shifted by XOR before the division. Boost's
  // engine omits the sequence's first point (the origin): its point k is point k + 1 here.
  boost::random::sobol engine(dim_);
  if (index > 0) engine.seed(static_cast<boost::random::sobol::result_type>(index - 1));
  Eigen::MatrixXd points(dim_, count);
  for (int j = 0; j < count; ++j) {
    for (int i = 0; i < dim_; ++i) {
      const std::uint64_t raw = index + j == 0 ? 0 : static_cast<std::uint64_t>(engine());
      // Keep the top 53 bits so that the result is an exact double strictly below 1.
      points(i, j) = static_cast<double>((raw ^ shift_[i]) >> 11) * 0x1p-53;
    }
  }
  return points;
}

}  // namespace springbok::design
