// Running observation normaliser: per-feature mean and variance of every observation seen so far,
// merged batch by batch with Chan et al.'s parallel update (in double), applied as
// x_hat = (x - mean) / sqrt(var + eps). Stored with the policy in checkpoints.
#pragma once

#include <Eigen/Core>

#include "learning/nn/types.h"

namespace springbok::ppo {

struct RunningNormalizer {
  Eigen::VectorXd mean;  ///< (D)
  Eigen::VectorXd var;   ///< (D), population variance.
  double count = 0.0;    ///< samples seen.
  double eps = 1e-8;

  /// Zero mean, unit variance, no samples, D features.
  void Reset(int dim);
  /// Merges the rows of X (n x D): with batch mean m_b, variance v_b and n samples,
  ///   delta = m_b - mean, c' = c + n, mean' = mean + delta n / c',
  ///   var' = (var c + v_b n + delta^2 c n / c') / c'.
  void Update(const nn::ConstMatrixRef& X);
  /// out = (X - mean) / sqrt(var + eps), row by row; out may alias X.
  void Apply(const nn::ConstMatrixRef& X, nn::MatrixRef out) const;
};

}  // namespace springbok::ppo
