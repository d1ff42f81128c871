// Adam (Kingma & Ba, 2015, Algorithm 1, as in torch.optim.Adam) and global gradient-norm clipping
// (as torch.nn.utils.clip_grad_norm_), over one flat parameter vector.
#pragma once

#include <cstdint>

#include "learning/nn/types.h"

namespace springbok::nn {

/// Coefficients in double, as PyTorch holds them: 1 - beta is formed in double and rounded to
/// float once (1 - 0.999f in float arithmetic is off by 1.3e-5 relative).
struct AdamConfig {
  double beta1 = 0.9;    ///< decay of the first-moment estimate.
  double beta2 = 0.999;  ///< decay of the second-moment estimate.
  double eps = 1e-8;     ///< added to sqrt(v_hat).
};

/// Optimiser state, one entry per parameter.
struct AdamState {
  Vector m;               ///< first moment.
  Vector v;               ///< second moment.
  std::int64_t step = 0;  ///< number of steps taken (t).

  /// Zero moments for n parameters.
  void Reset(int n);
};

/// One step at learning rate lr:
///   m <- b1 m + (1 - b1) g,  v <- b2 v + (1 - b2) g^2,  t <- t + 1,
///   theta <- theta - lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps).
void AdamStep(const AdamConfig& config, float lr, const Vector& grad, AdamState* state,
              Vector* theta);

/// Euclidean norm of grad (accumulated in double, in index order), then, if it exceeds max_norm,
/// grad <- grad * max_norm / (norm + 1e-6). Returns the norm before clipping.
double ClipGradNorm(float max_norm, Vector* grad);

}  // namespace springbok::nn
