// Forward kinematics and foot Jacobians of the quadruped tree.
#pragma once

#include "engine/data.h"
#include "engine/model.h"

namespace springbok::engine {

/// From data->q and data->v: the pose of every body in its parent (X_PB) and in the world (X_WB),
/// every body's velocity in its own frame (v_body; v_b = X_PB^-1 v_parent + S_b qd_b), and the
/// foot sphere centres p_WF. The base quaternion in q must be unit length.
void ForwardKinematics(const Model& model, Data* data);

/// Every body's velocity in its own frame for the generalised velocity v, from the poses X_PB of
/// ForwardKinematics (the velocity half of ForwardKinematics, for a velocity other than data.v).
void BodyVelocities(const Model& model, const Data& data, const VecV& v,
                    std::array<Motion, kNumBodies>* v_body);

/// World-frame foot Jacobians from the poses of ForwardKinematics: the velocity of the foot
/// sphere centre of leg l is v_WF = J_foot_base[l] v[0:6] + J_foot_leg[l] v[6+3l : 9+3l] (m/s).
void FootJacobians(const Model& model, Data* data);

/// Rotation R_WB of the base from the quaternion (w, x, y, z) stored in q[3:7].
Mat3 BaseRotation(const VecQ& q);

}  // namespace springbok::engine
