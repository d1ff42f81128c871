#include "learning/env/ftg.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace springbok::env {
namespace {

constexpr double kPi = std::numbers::pi;

// Stance half: the foot stays on the nominal height.
TEST(FtgTest, StanceIsZero) {
  for (double phi = 0.0; phi < kPi; phi += 0.01) EXPECT_EQ(FtgHeight(phi, 0.2), 0.0) << phi;
}

// Swing: h(-2k^3 + 3k^2) up, h(2k^3 - 9k^2 + 12k - 4) down, k = 2(phi - pi)/pi, evaluated here
// at hand-picked phases: lift-off 0, k = 1/2 -> h/2, apex h, k = 3/2 -> h/2, touch-down 0.
TEST(FtgTest, SwingProfileKnownValues) {
  const double h = 0.2;
  EXPECT_NEAR(FtgHeight(kPi, h), 0.0, 1e-15);
  EXPECT_NEAR(FtgHeight(1.25 * kPi, h), h * (-2.0 / 8.0 + 3.0 / 4.0), 1e-15);
  EXPECT_NEAR(FtgHeight(1.5 * kPi, h), h, 1e-15);
  EXPECT_NEAR(FtgHeight(1.75 * kPi, h), h * (2 * 3.375 - 9 * 2.25 + 12 * 1.5 - 4), 1e-15);
  EXPECT_NEAR(FtgHeight(2.0 * kPi - 1e-12, h), 0.0, 1e-9);
  // k = 0.3: 0.2 * (-2 * 0.027 + 3 * 0.09) = 0.0432.
  EXPECT_NEAR(FtgHeight(kPi + 0.15 * kPi, h), 0.0432, 1e-14);
}

// The profile is C1: zero slope at lift-off, apex and touch-down, continuous at the apex.
TEST(FtgTest, ProfileIsSmooth) {
  const double h = 0.2, e = 1e-6;
  for (double phi : {kPi, 1.5 * kPi, 2.0 * kPi}) {
    const double slope = (FtgHeight(phi + e, h) - FtgHeight(phi - e, h)) / (2 * e);
    EXPECT_NEAR(slope, 0.0, 1e-5) << phi;
  }
  EXPECT_NEAR(FtgHeight(1.5 * kPi - 1e-9, h), FtgHeight(1.5 * kPi + 1e-9, h), 1e-9);
}

// Phases outside [0, 2 pi) wrap: F(phi) = F(phi + 2 pi n).
TEST(FtgTest, HeightIsPeriodic) {
  for (double phi = 0.0; phi < 2 * kPi; phi += 0.1) {
    EXPECT_NEAR(FtgHeight(phi + 4 * kPi, 0.2), FtgHeight(phi, 0.2), 1e-12);
    EXPECT_NEAR(FtgHeight(phi - 2 * kPi, 0.2), FtgHeight(phi, 0.2), 1e-12);
  }
}

// phi <- (phi + 2 pi f dt) mod 2 pi: n steps at f complete f n dt cycles.
TEST(FtgTest, PhaseAdvanceFollowsFrequency) {
  EXPECT_NEAR(FtgAdvance(0.0, 1.25, 0.02), 2 * kPi * 0.025, 1e-15);
  EXPECT_NEAR(FtgAdvance(6.0, 1.0, 0.1), 6.0 + 0.2 * kPi - 2 * kPi, 1e-12);
  double phi = 0.0;
  int wraps = 0;
  for (int i = 0; i < 1000; ++i) {
    const double next = FtgAdvance(phi, 1.25, 0.02);
    if (next < phi) ++wraps;
    phi = next;
    ASSERT_GE(phi, 0.0);
    ASSERT_LT(phi, 2 * kPi);
  }
  // 1.25 Hz x 20 s = 25 cycles (the last wrap may land on either side of 2 pi by rounding).
  EXPECT_NEAR(wraps + phi / (2 * kPi), 25.0, 1e-9);
  EXPECT_EQ(FtgAdvance(1.0, 0.0, 0.02), 1.0);
}

TEST(FtgTest, TrotPairsDiagonalLegs) {
  const auto p = FtgTrotPhases();
  EXPECT_EQ(p[0], p[3]);  // LF, RH
  EXPECT_EQ(p[1], p[2]);  // RF, LH
  EXPECT_NEAR(std::abs(p[1] - p[0]), kPi, 1e-15);
}

}  // namespace
}  // namespace springbok::env
