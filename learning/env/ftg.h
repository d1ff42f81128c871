// Foot Trajectory Generator (after Lee et al., "Learning quadrupedal locomotion over challenging
// terrain", Science Robotics 2020, Sec. "Motion synthesis"): each leg i has a phase phi_i in
// [0, 2 pi) that advances with its frequency f_i = f0 + df_i,
//   phi_i <- (phi_i + 2 pi f_i dt) mod 2 pi,
// and a vertical foot offset F(phi_i) with k = 2 (phi_i - pi) / pi:
//   F = h (-2 k^3 + 3 k^2)          for k in [0, 1]   (swing up, phi in [pi, 3 pi / 2])
//   F = h (2 k^3 - 9 k^2 + 12 k - 4) for k in [1, 2]   (swing down, phi in [3 pi / 2, 2 pi))
//   F = 0                            otherwise          (stance, phi in [0, pi)),
// a cubic with zero slope at lift-off, apex (height h) and touch-down. The foot target in B is
// the nominal standing foot position plus F on z. Initial phases form a trot: LF and RH at 0, RF
// and LH at pi.
#pragma once

#include <array>

#include "engine/model.h"

namespace springbok::env {

/// Vertical foot offset F(phi) (m) of the FTG for clearance h (m) and phase phi (rad, any real:
/// it is wrapped to [0, 2 pi) first).
double FtgHeight(double phi, double clearance);

/// Phase after advancing phi (rad, in [0, 2 pi)) at frequency f (Hz) for dt (s), in [0, 2 pi).
double FtgAdvance(double phi, double frequency, double dt);

/// Trotting initial phases (rad), per leg LF, RF, LH, RH: 0, pi, pi, 0.
std::array<double, engine::kNumLegs> FtgTrotPhases();

}  // namespace springbok::env
