#include "learning/nn/adam.h"

#include <cmath>

namespace springbok::nn {

void AdamState::Reset(int n) {
  m.setZero(n);
  v.setZero(n);
  step = 0;
}

void AdamStep(const AdamConfig& c, float lr, const Vector& grad, AdamState* s, Vector* theta) {
  s->step += 1;
  const double t = static_cast<double>(s->step);
  const float b1 = static_cast<float>(c.beta1), one_minus_b1 = static_cast<float>(1.0 - c.beta1);
  const float b2 = static_cast<float>(c.beta2), one_minus_b2 = static_cast<float>(1.0 - c.beta2);
  const float bias1 = static_cast<float>(1.0 - std::pow(c.beta1, t));
  const float bias2_sqrt = static_cast<float>(std::sqrt(1.0 - std::pow(c.beta2, t)));
  const float step_size = lr / bias1;
  const float eps = static_cast<float>(c.eps);
  s->m = b1 * s->m + one_minus_b1 * grad;
  s->v = b2 * s->v + one_minus_b2 * grad.cwiseAbs2();
  theta->array() -= step_size * s->m.array() / (s->v.array().sqrt() / bias2_sqrt + eps);
}

double ClipGradNorm(float max_norm, Vector* grad) {
  double sum = 0.0;
  for (Eigen::Index i = 0; i < grad->size(); ++i) {
    sum += static_cast<double>((*grad)[i]) * (*grad)[i];
  }
  const double norm = std::sqrt(sum);
  if (norm > max_norm) *grad *= static_cast<float>(max_norm / (norm + 1e-6));
  return norm;
}

}  // namespace springbok::nn
