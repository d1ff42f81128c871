// engine::Model: everything about a quadruped that does not change while it is simulated. Built
// once (robots::AnymalC(), later the URDF importer), then shared read-only by every thread.
//
// Topology (fixed, compile time): a floating base and four legs LF, RF, LH, RH, each a chain of
// three revolute joints HAA -> HFE -> KFE. Joint index j = 3 * leg + k (k = 0 HAA, 1 HFE, 2 KFE);
// body index = 1 + j (body 0 is the base); the body of joint j is the child of that joint.
// Each moving body's frame has its origin on its joint axis and, in the zero configuration, the
// orientation of its parent; so the parent-to-joint placement is a pure translation.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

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
/// Joint index of level k (0 HAA, 1 HFE, 2 KFE) of leg l, and the body it moves.
constexpr int LegJoint(int l, int k) { return kJointsPerLeg * l + k; }
constexpr int LegBody(int l, int k) { return 1 + LegJoint(l, k); }

/// Simulation options.
struct Options {
  double dt = 0.005;                  // physics time step (s)
  Vec3 gravity{0.0, 0.0, -9.81};      // in W (m/s^2)
  double friction = 0.8;              // Coulomb friction coefficient of the terrain (default)
  int contact_iterations = 500;       // Gauss-Seidel sweeps of the contact solver (max, per
                                      // solve: a step whose extrapolated solve fails solves
                                      // once more without, engine/step.cc)
  double contact_tolerance = 1e-6;    // stop when no impulse changes by more than this (N s);
                                      // weight x dt is 2.6 N s at dt 5 ms
  bool contact_extrapolation = true;  // jump ahead along a slow sweeps' geometric convergence
                                      // (engine/contact_solver.cc, ExtrapolateImpulses); the
                                      // same stopping test, so as exact; false: plain sweeps
  double contact_margin = 0.005;      // detect contacts up to this gap (m) plus the distance
                                      // the shape can travel in the step (ShapeMargin,
                                      // FootMargin); a step whose impulses move a shape beyond
                                      // its margin detects again (engine/step.cc), so this is
                                      // slack, not a speed limit: larger only adds gap contacts
  double penetration_slop = 5e-4;     // penetration left uncorrected (m)
  double penetration_recovery = 0.2;  // fraction of the excess penetration removed per step
};

/// A collision shape of a body (other than the foot spheres), for contacts with the terrain.
/// Capsule: the segment from -half_length to +half_length along the shape's z axis, swept by
/// `radius`. Box: half extents along the shape's axes.
struct CollisionShape {
  enum class Type { kCapsule, kBox };
  Type type = Type::kCapsule;
  int body = 0;                      // body the shape is fixed to
  Transform X_BS;                    // pose of the shape in the body frame
  double radius = 0.0;               // capsule radius (m)
  double half_length = 0.0;          // capsule half length (m)
  Vec3 half_extents = Vec3::Zero();  // box half extents (m)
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

  VecJ q_lower;  // joint position limits (rad)
  VecJ q_upper;
  VecJ torque_limit;    // |tau| <= torque_limit (N m)
  VecJ velocity_limit;  // rad/s
  VecJ damping;         // viscous joint damping (N m s / rad)
  VecJ q_stand;         // standing pose (rad)
  /// Knee flexion of leg l is knee_flexion_sign[l] * q_KFE (+1 or -1): the sign that makes
  /// bending the knee a positive flexion, the coordinate of the knee springs
  /// (engine/joint_spring.h, robots/cam_knee.h). ANYmal C: -1 for the front legs (KFE stands at
  /// -0.8), +1 for the hind.
  std::array<double, kNumLegs> knee_flexion_sign{-1.0, -1.0, 1.0, 1.0};

  /// Foot sphere centre in the shank (KFE body) frame, per leg (m), and its radius (m).
  std::array<Vec3, kNumLegs> foot_offset;
  double foot_radius = 0.0;
  /// Shapes of the base, thighs and shanks that may touch the terrain.
  std::vector<CollisionShape> collision_shapes;

  ActuatorParams actuator;
  Options options;

  std::string name;
  std::array<std::string, kNumJoints> joint_names;

  /// Sum of the body masses (kg).
  double TotalMass() const;
};

/// Distance from a collision shape's origin to its farthest point (m): a box's half diagonal, a
/// capsule's half length plus radius. Inline: the body collision's cull takes it for every shape
/// near the ground each step.
inline double ShapeExtent(const CollisionShape& shape) {
  return shape.type == CollisionShape::Type::kBox ? shape.half_extents.norm()
                                                  : shape.half_length + shape.radius;
}

/// Upper bounds on lever arms over all configurations (m): `base`, on the distance from the base
/// origin to any point of the robot's collision geometry (foot spheres and shapes); `joint[j]`,
/// on the distance from joint j's origin to any such point of the bodies it moves. (A point of a
/// leg body is at most the leg's joint offsets between the two plus the body's farthest shape or
/// foot sphere away.)
struct ReachBounds {
  double base = 0.0;
  std::array<double, kNumJoints> joint{};
};
ReachBounds ComputeReachBounds(const Model& model);

/// Checks the invariants the algorithms rely on (positive masses, positive-definite inertias,
/// unit axes, ordered limits, finite numbers); throws std::invalid_argument naming the offending
/// body or joint.
void Validate(const Model& model);

/// The zero configuration: base at the origin, identity orientation, joints at 0.
VecQ NeutralConfiguration();

}  // namespace springbok::engine
