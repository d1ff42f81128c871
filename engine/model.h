// engine::Model: everything about a quadruped that does not change while it is simulated. Built
// once (robots::AnymalC(), later the URDF importer), then shared read-only by every thread.
//
// Topology (fixed, compile time): a floating base and four legs LF, RF, LH, RH, each a chain of
// three revolute joints HAA -> HFE -> KFE. Joint index j = 3 * leg + k (k = 0 HAA, 1 HFE, 2 KFE);
// body index = 1 + j (body 0 is the base); the body of joint j is the child of that joint.
// Each moving body's frame has its origin on its joint axis and, in the zero configuration, the
// orientation of its parent; so the parent-to-joint placement is a pure translation.
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

#include "engine/spatial.h"

namespace springbok::engine {

inline constexpr int kNumLegs = 4;
inline constexpr int kJointsPerLeg = 3;
inline constexpr int kNumJoints = kNumLegs * kJointsPerLeg;  // 12
inline constexpr int kNumBodies = 1 + kNumJoints;            // 13
inline constexpr int kNq = 7 + kNumJoints;                   // 19: p_WB, quat(w,x,y,z), joints
inline constexpr int kNv = 6 + kNumJoints;                   // 18: v_B, w_B, joint rates

using VecQ = Eigen::Matrix<double, kNq, 1>;
using VecV = Eigen::Matrix<double, kNv, 1>;
using VecJ = Eigen::Matrix<double, kNumJoints, 1>;
using MatV = Eigen::Matrix<double, kNv, kNv>;

/// Parent body of body `b` (b >= 1): the base for a hip, else the previous body of the leg.
constexpr int ParentBody(int b) { return (b - 1) % kJointsPerLeg == 0 ? 0 : b - 1; }
/// Leg of joint j.
constexpr int LegOfJoint(int j) { return j / kJointsPerLeg; }

/// Simulation options.
struct Options {
  double dt = 0.005;                  // physics time step (s)
  Vec3 gravity{0.0, 0.0, -9.81};      // in W (m/s^2)
};

/// PD position actuator of one joint: tau = kp (q* - q) + kd (qd* - qd), clamped to the limit.
struct ActuatorParams {
  VecJ kp = VecJ::Constant(80.0);  // N m / rad
  VecJ kd = VecJ::Constant(2.0);   // N m s / rad
};

struct Model {
  /// Spatial inertia of each body about its frame origin, in its frame (lumped fixed links).
  std::array<Inertia, kNumBodies> inertia;
  /// p_PJ: origin of joint j in its parent body's frame (m).
  std::array<Vec3, kNumJoints> joint_offset;
  /// Unit joint axis of joint j, in its parent's frame (= the child's frame at q_j = 0).
  std::array<Vec3, kNumJoints> joint_axis;

  VecJ q_lower;            // joint position limits (rad)
  VecJ q_upper;
  VecJ torque_limit;       // |tau| <= torque_limit (N m)
  VecJ velocity_limit;     // rad/s
  VecJ damping;            // viscous joint damping (N m s / rad)
  VecJ q_stand;            // standing pose (rad)

  /// Foot sphere centre in the shank (KFE body) frame, per leg (m), and its radius (m).
  std::array<Vec3, kNumLegs> foot_offset;
  double foot_radius = 0.0;

  ActuatorParams actuator;
  Options options;

  std::string name;
  std::array<std::string, kNumJoints> joint_names;

  /// Sum of the body masses (kg).
  double TotalMass() const;
};

/// Checks the invariants the algorithms rely on (positive masses, positive-definite inertias,
/// unit axes, ordered limits, finite numbers); throws std::invalid_argument naming the offending
/// body or joint.
void Validate(const Model& model);

/// The zero configuration: base at the origin, identity orientation, joints at 0.
VecQ NeutralConfiguration();

}  // namespace springbok::engine
