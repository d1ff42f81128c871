#include "tests/support/random_state.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace springbok::testing {
namespace {
double Uniform(std::mt19937_64* rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(*rng);
}
}  // namespace

engine::VecQ RandomConfiguration(const engine::Model& model, std::mt19937_64* rng) {
  engine::VecQ q;
  for (int i = 0; i < 3; ++i) q[i] = Uniform(rng, -1.0, 1.0);
  std::normal_distribution<double> normal;
  Eigen::Vector4d quat(normal(*rng), normal(*rng), normal(*rng), normal(*rng));
  quat.normalize();
  q.segment<4>(3) = quat;
  for (int j = 0; j < engine::kNumJoints; ++j) {
    const double lo = std::max(model.q_lower[j], -std::numbers::pi);
    const double hi = std::min(model.q_upper[j], std::numbers::pi);
    q[7 + j] = Uniform(rng, lo, hi);
  }
  return q;
}

engine::VecV RandomVelocity(std::mt19937_64* rng, double scale) {
  engine::VecV v;
  for (int i = 0; i < engine::kNv; ++i) v[i] = Uniform(rng, -scale, scale);
  return v;
}

engine::VecV RandomForce(std::mt19937_64* rng, double scale) {
  engine::VecV f;
  for (int i = 0; i < engine::kNv; ++i) f[i] = Uniform(rng, -scale, scale);
  return f;
}

}  // namespace springbok::testing
