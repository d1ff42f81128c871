// Analytic inverse kinematics of one 3-DoF leg (HAA about x, HFE and KFE about y) of an
// engine::Model, from a foot-sphere centre in the base frame B to the leg's three joint angles.
//
// Geometry read from the model (engine/model.h): HAA origin o_0 in B, HFE origin o_1 in the hip,
// KFE origin o_2 in the thigh, foot centre f in the shank. Both y-rotations leave the y
// coordinate alone, so in the hip frame the foot sits at the constant lateral offset
// d = o_1y + o_2y + f_y from the HAA axis. Solving, with r = p_BF - o_0 (foot relative to HAA):
//   HAA  the foot in the hip frame is (x, d, z_h) with z_h = -sqrt(r_y^2 + r_z^2 - d^2) (the foot
//        below the hip); q_HAA = atan2(r_z, r_y) - atan2(z_h, d).
//   KFE  in the HFE frame's x-z plane, s = (x - o_1x, z_h - o_1z) = R(q_HFE) (k + R(q_KFE) g) with
//        k = (o_2x, o_2z), g = (f_x, f_z); |s|^2 = |k|^2 + |g|^2 + 2|k||g| cos(alpha), alpha =
//        q_KFE - (angle(g) - angle(k)); alpha = sign * acos(...) with sign the knee's
//        Model::knee_flexion_sign (the branch the robot stands in).
//   HFE  q_HFE = angle(k + R(q_KFE) g) - angle(s), angles measured as atan2(z, x) (a y-rotation
//        by +q turns x-z vectors by -q in that convention).
// Targets out of reach are projected onto the workspace (the clamped cosine / radicand) and
// flagged. Angles are wrapped to (-pi, pi].
#pragma once

#include <array>

#include "engine/model.h"

namespace springbok::env {

/// Precomputed geometry of the four legs of a model.
struct LegGeometry {
  std::array<engine::Vec3, engine::kNumLegs> p_B_haa;       ///< HAA origin o_0 in B (m).
  std::array<engine::Vec3, engine::kNumLegs> p_hip_hfe;     ///< HFE origin o_1 in the hip (m).
  std::array<engine::Vec3, engine::kNumLegs> p_thigh_kfe;   ///< KFE origin o_2 in the thigh (m).
  std::array<engine::Vec3, engine::kNumLegs> p_shank_foot;  ///< foot centre f in the shank (m).
  std::array<double, engine::kNumLegs> knee_sign;           ///< Model::knee_flexion_sign.
};

/// Reads the leg geometry of `model`. Throws std::invalid_argument unless the joint axes are
/// x, y, y (HAA, HFE, KFE) in every leg.
LegGeometry MakeLegGeometry(const engine::Model& model);

/// Foot-sphere centre of leg `leg` in B (m) for its joint angles q_leg (HAA, HFE, KFE; rad):
/// the forward kinematics the IK inverts.
engine::Vec3 LegForwardKinematics(const LegGeometry& geometry, int leg, const engine::Vec3& q_leg);

/// Joint angles (HAA, HFE, KFE; rad) that put leg `leg`'s foot centre at p_BF (m, in B), in the
/// knee branch of LegGeometry::knee_sign. Returns false if the target was out of reach (the
/// angles then reach the nearest workspace point along the clamped radicand and cosine).
bool LegInverseKinematics(const LegGeometry& geometry, int leg, const engine::Vec3& p_BF,
                          engine::Vec3* q_leg);

}  // namespace springbok::env
