#include "robots/anymal_c.h"

#include <array>

namespace springbok::robots {
namespace {

using engine::Inertia;
using engine::Mat3;
using engine::Vec3;

// One body: mass (kg), centre of mass (m) and inertia about the centre of mass (kg m^2, entries
// xx yy zz xy xz yz), all in the body frame (origin on the joint axis, base-aligned at q = 0).
struct BodyRow {
  double mass;
  std::array<double, 3> com;
  std::array<double, 6> inertia;
};

Inertia MakeInertia(const BodyRow& row) {
  const auto& i = row.inertia;
  Mat3 I_c;
  I_c << i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2];
  return Inertia::FromMassComInertia(row.mass, Vec3(row.com[0], row.com[1], row.com[2]), I_c);
}

// Lumped from the reference URDF. Base: base + base_inertia + shells, cameras, lidar, battery,
// handles and the four HAA drives (fixed to the base). Hip: HAA output + hip + HFE drive. Thigh:
// HFE output + thigh + KFE drive. Shank: KFE output + shank + foot.
constexpr std::array<BodyRow, engine::kNumBodies> kBodies = {{
    {26.37317,
     {-0.0177939431437, -0.000178169613287, 0.00850433901565},
     {0.216711743308, 1.78516168862, 1.83369944958, 0.00922381130735, 0.0589331887048,
      -0.000163778017293}},
    // LF
    {2.781,
     {0.056660625674, 0.017393887091, -0.000460841423948},
     {0.00329552642971, 0.00493829990414, 0.00583295323459, -4.4534642638e-05, -9.79127298631e-05,
      0.000135808890305}},
    {3.071,
     {-4.64995117647e-05, 0.0308147183328, -0.245695734289},
     {0.0299040493329, 0.029563793514, 0.0048610845306, -4.42919017775e-05, -9.44799611676e-05,
      0.00414242595281}},
    {0.58842,
     {0.0612527694504, 0.00546199925223, -0.0806597811087},
     {0.00881037982134, 0.0101611414364, 0.00154978408097, 5.3571329226e-05, 0.00181935369481,
      -2.26604268385e-05}},
    // RF
    {2.781,
     {0.0567633225456, -0.017393887091, -0.000460841423948},
     {0.00329552642971, 0.00494012090453, 0.00583477423498, -4.50297155152e-05, 0.000100004277826,
      -0.000135808890304}},
    {3.071,
     {4.64995113548e-05, -0.0308147183328, -0.245695734289},
     {0.0299040493329, 0.029563793514, 0.0048610845306, -4.43959017783e-05, 0.00011479396112,
      -0.00414242595281}},
    {0.58842,
     {0.0612527694504, -0.00546199925223, -0.0806597811087},
     {0.00881037982134, 0.0101611414364, 0.00154978408097, -5.3571329226e-05, 0.00181935369481,
      2.26604268385e-05}},
    // LH
    {2.781,
     {-0.0567633225461, 0.017393887091, -0.000460841423942},
     {0.00329552642971, 0.00494012090454, 0.00583477423498, -4.50297155182e-05, -0.000100004277824,
      0.000135808890305}},
    {3.071,
     {-4.64995117893e-05, 0.0308147183328, -0.245695734289},
     {0.0299040493329, 0.029563793514, 0.0048610845306, -4.43959017771e-05, -0.00011479396117,
      0.00414242595281}},
    {0.58842,
     {-0.0612527694504, 0.00546199925224, -0.0806597811087},
     {0.00881037982134, 0.0101611414364, 0.00154978408097, -5.35713292259e-05, -0.00181935369481,
      -2.26604268384e-05}},
    // RH
    {2.781,
     {-0.0566606256744, -0.017393887091, -0.000460841423954},
     {0.00329552642971, 0.00493829990415, 0.0058329532346, -4.45346426349e-05, 9.79127298648e-05,
      -0.000135808890304}},
    {3.071,
     {4.64995113794e-05, -0.0308147183328, -0.245695734289},
     {0.0299040493329, 0.029563793514, 0.0048610845306, -4.42919017779e-05, 9.44799611221e-05,
      -0.00414242595281}},
    {0.58842,
     {-0.0612527694504, -0.00546199925223, -0.0806597811087},
     {0.00881037982134, 0.0101611414364, 0.00154978408097, 5.3571329226e-05, -0.00181935369481,
      2.26604268386e-05}},
}};

// Leg geometry: the hip (HAA) origin in the base, the HFE origin in the hip and the KFE origin in
// the thigh, mirrored by the leg's front/hind sign sx and left/right sign sy.
constexpr double kHipX = 0.2999, kHipY = 0.104;
constexpr double kHfeX = 0.0599, kHfeY = 0.08381;
constexpr double kKfeY = 0.1003, kKfeZ = -0.285;
constexpr double kFootX = 0.08795, kFootY = 0.01305, kFootZ = -0.31547;
constexpr std::array<double, engine::kNumLegs> kSx = {1.0, 1.0, -1.0, -1.0};
constexpr std::array<double, engine::kNumLegs> kSy = {1.0, -1.0, 1.0, -1.0};
constexpr std::array<const char*, engine::kNumLegs> kLegNames = {"LF", "RF", "LH", "RH"};

// Collision shapes, our simplification of the description's primitives: the base as one box
// around the trunk, the face modules and the hip drives; each thigh as a capsule along its
// structural box; each shank as a capsule along the foot adapter, stopping short of the foot
// sphere (which the feet's own analytic collision handles).
constexpr double kBaseHalfX = 0.5245, kBaseHalfY = 0.1425, kBaseHalfZ = 0.09;
constexpr double kThighY = 0.03, kThighZ = -0.1413, kThighRadius = 0.04, kThighHalfLength = 0.10;
constexpr double kShankZ = -0.15, kShankRadius = 0.0175, kShankHalfLength = 0.12;
constexpr std::array<const char*, engine::kJointsPerLeg> kJointNames = {"HAA", "HFE", "KFE"};

}  // namespace

engine::VecJ AnymalCStandingPose() {
  engine::VecJ q;
  for (int l = 0; l < engine::kNumLegs; ++l)
    q.segment<3>(3 * l) << 0.0, 0.4 * kSx[l], -0.8 * kSx[l];
  return q;
}

engine::Model AnymalC() {
  engine::Model model;
  model.name = "anymal_c";
  for (int b = 0; b < engine::kNumBodies; ++b) model.inertia[b] = MakeInertia(kBodies[b]);
  for (int l = 0; l < engine::kNumLegs; ++l) {
    const double sx = kSx[l], sy = kSy[l];
    const int j = 3 * l;
    model.joint_offset[j] = Vec3(sx * kHipX, sy * kHipY, 0.0);
    model.joint_offset[j + 1] = Vec3(sx * kHfeX, sy * kHfeY, 0.0);
    model.joint_offset[j + 2] = Vec3(0.0, sy * kKfeY, kKfeZ);
    model.joint_axis[j] = Vec3::UnitX();
    model.joint_axis[j + 1] = Vec3::UnitY();
    model.joint_axis[j + 2] = Vec3::UnitY();
    model.foot_offset[l] = Vec3(sx * kFootX, sy * kFootY, kFootZ);
    // HAA limits are mirrored left/right: [-0.72, 0.49] on the left legs.
    model.q_lower.segment<3>(j) << (sy > 0 ? -0.72 : -0.49), -9.42477796077, -9.42477796077;
    model.q_upper.segment<3>(j) << (sy > 0 ? 0.49 : 0.72), 9.42477796077, 9.42477796077;
    for (int k = 0; k < engine::kJointsPerLeg; ++k) {
      model.joint_names[j + k] = std::string(kLegNames[l]) + "_" + kJointNames[k];
    }
  }
  model.torque_limit.setConstant(80.0);
  model.velocity_limit.setConstant(7.5);
  model.damping.setZero();
  model.q_stand = AnymalCStandingPose();
  model.foot_radius = 0.03;
  engine::CollisionShape base;
  base.type = engine::CollisionShape::Type::kBox;
  base.body = 0;
  base.half_extents = Vec3(kBaseHalfX, kBaseHalfY, kBaseHalfZ);
  model.collision_shapes.push_back(base);
  for (int l = 0; l < engine::kNumLegs; ++l) {
    engine::CollisionShape thigh;
    thigh.type = engine::CollisionShape::Type::kCapsule;
    thigh.body = 1 + 3 * l + 1;
    thigh.X_BS.p = Vec3(0.0, kSy[l] * kThighY, kThighZ);
    thigh.radius = kThighRadius;
    thigh.half_length = kThighHalfLength;
    model.collision_shapes.push_back(thigh);
    engine::CollisionShape shank;
    shank.type = engine::CollisionShape::Type::kCapsule;
    shank.body = 1 + 3 * l + 2;
    shank.X_BS.p = Vec3(kSx[l] * kFootX, kSy[l] * kFootY, kShankZ);
    shank.radius = kShankRadius;
    shank.half_length = kShankHalfLength;
    model.collision_shapes.push_back(shank);
  }
  engine::Validate(model);
  return model;
}

}  // namespace springbok::robots
