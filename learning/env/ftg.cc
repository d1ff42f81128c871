#include "learning/env/ftg.h"

#include <cmath>
#include <numbers>

namespace springbok::env {
namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;

double Wrap2Pi(double phi) {
  phi = std::fmod(phi, kTwoPi);
  if (phi < 0.0) phi += kTwoPi;
  return phi >= kTwoPi ? 0.0 : phi;  // fmod can round up to 2 pi after the shift
}
}  // namespace

double FtgHeight(double phi, double clearance) {
  const double k = 2.0 * (Wrap2Pi(phi) - std::numbers::pi) / std::numbers::pi;
  if (k < 0.0) return 0.0;
  if (k <= 1.0) return clearance * (-2.0 * k * k * k + 3.0 * k * k);
  return clearance * (2.0 * k * k * k - 9.0 * k * k + 12.0 * k - 4.0);
}

double FtgAdvance(double phi, double frequency, double dt) {
  return Wrap2Pi(phi + kTwoPi * frequency * dt);
}

std::array<double, engine::kNumLegs> FtgTrotPhases() {
  return {0.0, std::numbers::pi, std::numbers::pi, 0.0};
}

}  // namespace springbok::env
