// The physics step: the staged pipeline that advances one robot by model.options.dt.
#pragma once

#include "engine/data.h"
#include "engine/model.h"

namespace springbok::engine {

/// Semi-implicit Euler position update from the new velocity data->v: p_WB += dt R_WB v_B,
/// quat <- quat * exp(dt w_B / 2) (renormalised, so it stays on the unit sphere), joints
/// += dt qd; advances data->time.
void Integrate(const Model& model, Data* data);

/// Advances data by one step of model.options.dt:
///   ForwardKinematics -> BiasForces -> MassMatrix -> motor and passive torques (implicit PD and
///   damping) -> factor M + dt Kd + dt^2 Kp -> vdot -> saturation check -> v += dt vdot ->
///   Integrate.
/// Inputs are data->q_target, qd_target and tau_feedforward. Afterwards data->tau_motor holds the
/// motor torque that was applied (|tau| <= torque_limit), data->tau_passive the passive torque,
/// and data->vdot the acceleration. Performs no heap allocation.
void Step(const Model& model, Data* data);

}  // namespace springbok::engine
