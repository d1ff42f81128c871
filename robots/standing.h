// Placing a robot in its standing pose on a terrain, and the static knee torque of that pose: the
// start state of tests, benchmarks and environment resets, and the input of the first-principles
// cam design.
#pragma once

#include "engine/data.h"
#include "engine/model.h"
#include "terrains/heightfield.h"

namespace springbok::robots {

/// Resets the state of `data` to the standing pose model.q_stand at rest: base level at (x, y)
/// (m, in W), at the height where the foot with the highest ground under it touches
/// (terrain.Height under each foot sphere + foot radius; the other feet may hang above uneven
/// ground), plus `clearance` (m). PD targets = the pose; contact warm start cleared; time, inputs
/// and the knee springs untouched. Runs ForwardKinematics.
void PlaceStanding(const engine::Model& model, const terrains::Heightfield& terrain, double x,
                   double y, engine::Data* data, double clearance = 0.0);

/// Height (m) of the base origin above flat ground when the robot stands level in pose
/// model.q_stand with its lowest foot touching.
double StandingBaseHeight(const engine::Model& model);

/// Joint torques (N m) that hold the robot statically in pose q_joints, level, with the weight
/// shared equally by the four feet and no horizontal foot forces: tau = g_J(q) - sum_l
/// J_l^T f_l, f_l = (0, 0, m g / 4) in W, with g_J the joints' gravity torques. Exact for a pose
/// whose feet are placed so that this distribution balances the base (e.g. symmetric stances).
engine::VecJ StaticStandingTorque(const engine::Model& model, const engine::VecJ& q_joints);

}  // namespace springbok::robots
