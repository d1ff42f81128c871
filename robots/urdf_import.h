// URDF import: an engine::Model from the URDF of any 12-DoF quadruped with a floating base and four
// HAA -> HFE -> KFE legs (parsed by urdfdom).
//
// Structure. The root is the one link without a parent; the base body is the root together with
// every link attached to it through fixed joints. Moving joints are `revolute` or `continuous`;
// there must be 12, four of them attached to the base body (the hips), each starting a chain of
// exactly three. `prismatic`, `floating` and `planar` joints are rejected.
//
// Legs. A leg is LF, RF, LH or RH by the first two letters of its hip joint's name (followed by a
// non-letter, any case) when all four hips are named so, else by the position of the hip joint in
// the base frame at q = 0: x > 0 front, y > 0 left. That slot also decides front/hind for the
// standing pose.
//
// Lumping. Every link is lumped into the moving body it is fixed to: mass, first moment and
// rotational inertia are summed exactly (each <inertial> rotated and shifted into the body frame,
// parallel-axis theorem). A link's mass must be finite and >= 0 and its <inertia> positive
// semi-definite (fixed parts may be degenerate); each lumped body needs a positive mass and a
// positive-definite inertia about its centre of mass. Body frames follow engine/model.h: origin
// at the joint origin, orientation of the base at q = 0, so placements are translations and axes
// are unit vectors in the parent body's coordinates (any direction; the URDF joint frames may be
// rotated arbitrarily).
//
// Joint data. revolute <limit lower/upper> -> q_lower/q_upper (continuous: -inf/+inf); effort ->
// torque_limit; velocity -> velocity_limit; <dynamics damping> -> damping. PD gains and options:
// the engine defaults. Standing pose: HAA 0, HFE +0.4 / KFE -0.8 on the front legs and -0.4 /
// +0.8 on the hind legs, each sign flipped when that joint's axis points along -y (so the pose is
// the same physical posture as the built-in ANYmal C's), clamped into the joint limits.
//
// Collision (meshes are ignored):
//   foot     the <sphere> of the knee (KFE) body farthest from the knee axis origin, per leg: its
//            centre is foot_offset, its radius foot_radius (all four must be equal);
//   base     one box: the base-frame axis-aligned bounding box of all base primitives (box,
//            cylinder and sphere, exact extents of the rotated primitives);
//   thigh,   one capsule (HFE and KFE bodies): from the body's primitive with the largest
//   shank    dimension (the foot sphere excluded). A cylinder keeps its axis and radius; a box
//            becomes a capsule along its longest edge with radius the larger of the two other
//            half extents; a sphere becomes a capsule of zero length. The segment spans the
//            primitive's length (half_length = length / 2 - radius, at least 0); on the knee body
//            it is then shortened at the foot end so that the capsule does not reach into the foot
//            sphere (the feet have their own analytic collision);
//   hip      none (HAA bodies carry no shapes, as in the built-in model).
//
// Errors: UrdfImportError, whose message starts with the file (source) name and names the link,
// joint or value at fault. The XML is first checked with TinyXML 1 (the parser Debian's urdfdom
// 3.0 uses) so that a malformed file gets its line number. urdfdom's error messages are captured
// into the exception instead of being printed, and any of them rejects the file, even where
// urdfdom itself carries on (it logs a mass of "nan" and reads it as 0); its warnings (undefined
// materials and the like, about parts that are not imported) are dropped. Rotations in the file
// are read through urdfdom's quaternions (exact to rounding).
#pragma once

#include <stdexcept>
#include <string>

#include "engine/model.h"

namespace springbok::robots {

/// A URDF that cannot be read or is not a quadruped of the supported shape.
class UrdfImportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Reads and imports the URDF file at `path` (see the file comment for the mapping). The model
/// is named after the <robot name>, passes engine::Validate, and has the engine's default PD
/// gains and options. Throws UrdfImportError naming `path` and what is wrong.
engine::Model ImportUrdf(const std::string& path);

/// As ImportUrdf, from the URDF text `xml`; `source_name` names it in error messages.
engine::Model ImportUrdfString(const std::string& xml, const std::string& source_name);

}  // namespace springbok::robots
