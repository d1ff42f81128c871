// Articulated-body algorithm for forward dynamics with a floating base (Featherstone 2008,
// Table 9.6 adapted to a free-floating root; gravity by the fictitious-acceleration trick).
#pragma once

#include "engine/data.h"
#include "engine/model.h"

namespace springbok::engine {

/// Forward dynamics vdot = (M + diag(0, armature))^-1 (tau - C(q, v) v - g(q)) in O(n), for the
/// state in data->q, data->v and the poses and velocities of a prior ForwardKinematics. tau is
/// the generalised force (kNv x 1: base wrench in B, then joint torques); `armature` is added to
/// each joint's articulated inertia (0 for the plain dynamics). Writes and returns data->vdot;
/// leaves in data->a_body the bodies' gravity-free spatial accelerations expressed in W (about
/// W's origin).
const VecV& Aba(const Model& model, Data* data, const VecV& tau,
                const VecJ& armature = VecJ::Zero());

}  // namespace springbok::engine
