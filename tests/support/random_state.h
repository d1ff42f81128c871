// Seeded random robot states for tests and benchmarks.
#pragma once

#include <random>

#include "engine/model.h"

namespace springbok::testing {

/// A random configuration: base position in [-1, 1]^3, a uniformly random unit quaternion,
/// joint angles uniform in [-pi, pi] (or within the model's limits when those are tighter).
engine::VecQ RandomConfiguration(const engine::Model& model, std::mt19937_64* rng);

/// A random velocity with every entry uniform in [-scale, scale].
engine::VecV RandomVelocity(std::mt19937_64* rng, double scale = 2.0);

/// A random generalised force with every entry uniform in [-scale, scale].
engine::VecV RandomForce(std::mt19937_64* rng, double scale = 50.0);

}  // namespace springbok::testing
