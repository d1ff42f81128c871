// The physics step: the staged pipeline that advances one robot by model.options.dt.
#pragma once

#include "engine/data.h"
#include "engine/model.h"
#include "terrains/heightfield.h"

namespace springbok::engine {

/// Semi-implicit Euler position update from the new velocity data->v: p_WB += dt R_WB v_B,
/// quat <- quat * exp(dt w_B / 2) (renormalised, so it stays on the unit sphere), joints
/// += dt qd; advances data->time.
void Integrate(const Model& model, Data* data);

/// Advances data by one step of model.options.dt on `terrain`:
///   ForwardKinematics -> BiasForces -> MassMatrix -> collision (feet, bodies) -> motor and
///   passive torques (implicit PD, damping, knee springs) -> factor H = M + dt Kd + dt^2 Kp (+ the
///   springs' and damping's diagonal) -> free velocity
///   -> contacts and joint limits (engine/contact_solver.h) -> torque saturation check -> new
///   velocity -> [if that velocity carries a foot or shape farther than the margin it was
///   detected with: collision again with the new velocity's margins, and the solve again;
///   data->redetected] -> position correction (split) -> Integrate.
/// Inputs are data->q_target, qd_target, tau_feedforward and the external wrench. Afterwards
/// data->tau_motor holds the motor torque that was applied (within the torque-speed envelope of
/// engine/actuation.h), data->tau_passive the passive torque (damping + springs),
/// data->tau_spring the knee springs' part of it, data->vdot the mean acceleration over the step
/// and the contact results their forces. Performs no heap allocation on the common path (feet
/// only).
void Step(const Model& model, const terrains::Heightfield& terrain, Data* data);

/// The same step with no terrain (free flight): joint limits only.
void Step(const Model& model, Data* data);

}  // namespace springbok::engine
