// Recursive Newton-Euler inverse dynamics (Featherstone 2008, Table 5.1, with a floating base).
#pragma once

#include "engine/data.h"
#include "engine/model.h"

namespace springbok::engine {

/// Inverse dynamics tau = M(q) vdot + C(q, v) v + g(q) (kNv x 1), for the state in data->q,
/// data->v and the poses and velocities of a prior ForwardKinematics. The base part of tau is the
/// wrench on the base in B, the joint part the joint torques. Gravity is model.options.gravity.
/// Uses data->a_body and data->f_body as workspace.
VecV Rnea(const Model& model, Data* data, const VecV& vdot);

/// data->bias = Rnea(model, data, 0): Coriolis, centrifugal and gravity forces.
void BiasForces(const Model& model, Data* data);

}  // namespace springbok::engine
