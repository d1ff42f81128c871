// The URDF importer: the reference ANYmal C URDF gives the built-in model; a variant with rotated
// joint frames and renamed legs gives the same model; every malformed file gets a clear error;
// no mutated file crashes the importer.
#include "robots/urdf_import.h"

#include <gtest/gtest.h>
#include <tinyxml.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "robots/anymal_c.h"

namespace springbok::robots {
namespace {

using engine::CollisionShape;
using engine::kNumJoints;
using engine::kNumLegs;
using engine::Mat3;
using engine::Model;
using engine::Transform;
using engine::Vec3;

const std::string kUrdfPath = std::string(SPRINGBOK_TEST_DATA_DIR) + "/anymal_c.urdf";
constexpr double kTol = 1e-9;

const std::string& AnymalUrdf() {
  static const std::string text = [] {
    std::ifstream in(kUrdfPath);
    std::ostringstream out;
    out << in.rdbuf();
    return out.str();
  }();
  return text;
}

// `text` with the first occurrence of `from` at or after `start` replaced by `to`.
std::string ReplaceOnce(std::string text, const std::string& from, const std::string& to,
                        size_t start = 0) {
  const size_t pos = text.find(from, start);
  EXPECT_NE(pos, std::string::npos) << "edit target not found: " << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

// `text` with the first `from` inside the element that opens with `open` replaced by `to`.
std::string EditIn(const std::string& text, const std::string& open, const std::string& from,
                   const std::string& to) {
  const size_t start = text.find(open);
  EXPECT_NE(start, std::string::npos) << "element not found: " << open;
  return ReplaceOnce(text, from, to, start == std::string::npos ? 0 : start);
}

std::string EditLink(const std::string& text, const std::string& link, const std::string& from,
                     const std::string& to) {
  return EditIn(text, "<link name=\"" + link + "\"", from, to);
}

std::string EditJoint(const std::string& text, const std::string& joint, const std::string& from,
                      const std::string& to) {
  return EditIn(text, "<joint name=\"" + joint + "\"", from, to);
}

// `text` without the <inertial> element of link `link`.
std::string RemoveInertial(std::string text, const std::string& link) {
  const size_t start = text.find("<link name=\"" + link + "\"");
  const size_t end = text.find("</link>", start);
  const size_t open = text.find("<inertial>", start);
  EXPECT_TRUE(start != std::string::npos && open < end) << link << " has no <inertial>";
  if (!(start != std::string::npos && open < end)) return text;
  const size_t close = text.find("</inertial>", open) + std::string("</inertial>").size();
  return text.erase(open, close - open);
}

std::string AddBeforeRobotEnd(const std::string& text, const std::string& xml) {
  return ReplaceOnce(text, "</robot>", xml + "\n</robot>");
}

// Expects an UrdfImportError whose message names the source and contains every `part`.
void ExpectError(const std::string& xml, std::initializer_list<std::string> parts) {
  const std::string source = "edited_anymal.urdf";
  try {
    ImportUrdfString(xml, source);
    ADD_FAILURE() << "imported without an error; expected one mentioning " << *parts.begin();
  } catch (const UrdfImportError& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(source + ": ", 0), 0u) << message;
    for (const std::string& part : parts) {
      EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' not in: " << message;
    }
  }
}

template <typename Derived>
double MaxAbs(const Eigen::MatrixBase<Derived>& a) {
  return a.cwiseAbs().maxCoeff();
}

// Largest deviations between two models, per field.
struct Deviation {
  double mass = 0, h = 0, I_o = 0, offset = 0, axis = 0, limits = 0, foot = 0, stand = 0;
};

Deviation Compare(const Model& a, const Model& b) {
  Deviation d;
  for (int i = 0; i < engine::kNumBodies; ++i) {
    d.mass = std::max(d.mass, std::abs(a.inertia[i].mass - b.inertia[i].mass));
    d.h = std::max(d.h, MaxAbs(a.inertia[i].h - b.inertia[i].h));
    d.I_o = std::max(d.I_o, MaxAbs(a.inertia[i].I_o - b.inertia[i].I_o));
  }
  for (int j = 0; j < kNumJoints; ++j) {
    d.offset = std::max(d.offset, MaxAbs(a.joint_offset[j] - b.joint_offset[j]));
    d.axis = std::max(d.axis, MaxAbs(a.joint_axis[j] - b.joint_axis[j]));
  }
  d.limits = std::max({(a.q_lower - b.q_lower).cwiseAbs().maxCoeff(),
                       (a.q_upper - b.q_upper).cwiseAbs().maxCoeff(),
                       (a.torque_limit - b.torque_limit).cwiseAbs().maxCoeff(),
                       (a.velocity_limit - b.velocity_limit).cwiseAbs().maxCoeff(),
                       (a.damping - b.damping).cwiseAbs().maxCoeff()});
  for (int l = 0; l < kNumLegs; ++l)
    d.foot = std::max(d.foot, MaxAbs(a.foot_offset[l] - b.foot_offset[l]));
  d.foot = std::max(d.foot, std::abs(a.foot_radius - b.foot_radius));
  d.stand = (a.q_stand - b.q_stand).cwiseAbs().maxCoeff();
  return d;
}

void ExpectSameModel(const Model& a, const Model& b, const char* label) {
  const Deviation d = Compare(a, b);
  std::printf(
      "%s: max |deviation| mass %.3g, h %.3g, I_o %.3g, joint offset %.3g, axis %.3g, limits "
      "%.3g, foot %.3g, q_stand %.3g\n",
      label, d.mass, d.h, d.I_o, d.offset, d.axis, d.limits, d.foot, d.stand);
  EXPECT_LT(d.mass, kTol);
  EXPECT_LT(d.h, kTol);
  EXPECT_LT(d.I_o, kTol);
  EXPECT_LT(d.offset, kTol);
  EXPECT_LT(d.axis, kTol);
  EXPECT_LT(d.limits, kTol);
  EXPECT_LT(d.foot, kTol);
  EXPECT_LT(d.stand, kTol);
  EXPECT_EQ(a.knee_flexion_sign, b.knee_flexion_sign);
  EXPECT_EQ(a.actuator.kp, b.actuator.kp);
  EXPECT_EQ(a.actuator.kd, b.actuator.kd);
  EXPECT_EQ(a.options.dt, b.options.dt);
  EXPECT_EQ(a.options.gravity, b.options.gravity);
  ASSERT_EQ(a.collision_shapes.size(), b.collision_shapes.size());
  for (size_t i = 0; i < a.collision_shapes.size(); ++i) {
    EXPECT_EQ(a.collision_shapes[i].type, b.collision_shapes[i].type) << "shape " << i;
    EXPECT_EQ(a.collision_shapes[i].body, b.collision_shapes[i].body) << "shape " << i;
  }
}

// The reference URDF imports to the built-in ANYmal C: every body, joint, limit, foot and the
// standing pose to 1e-9, the same joint names, default gains, and collision shapes of the same
// types on the same bodies.
TEST(UrdfImportTest, ReferenceUrdfGivesTheBuiltInAnymalC) {
  const Model imported = ImportUrdf(kUrdfPath);
  const Model builtin = AnymalC();
  EXPECT_EQ(imported.name, "anymal");  // the <robot name>; the built-in calls itself anymal_c
  EXPECT_EQ(imported.joint_names, builtin.joint_names);
  ExpectSameModel(imported, builtin, "reference URDF vs AnymalC()");
  EXPECT_NEAR(imported.TotalMass(), 52.13485, 1e-9);  // the sum of the URDF's 70 link masses
  EXPECT_NO_THROW(engine::Validate(imported));
}

// The collision shapes follow the documented mapping, computed here by hand from the URDF's
// numbers; the deviations from the built-in table's simplified shapes are printed.
TEST(UrdfImportTest, CollisionShapesFollowTheDocumentedMapping) {
  const Model m = ImportUrdf(kUrdfPath);
  const Model builtin = AnymalC();
  ASSERT_EQ(m.collision_shapes.size(), 9u);
  // Base: bounding box of trunk (z +-0.09), faces (x to +-0.5245), hip-drive cylinders (radius
  // 0.09 about x at y +-0.07, so y to +-0.16) and the lidar cage (z to 0.0735 + 0.06 + 0.06).
  const CollisionShape& base = m.collision_shapes[0];
  EXPECT_EQ(base.type, CollisionShape::Type::kBox);
  EXPECT_LT(MaxAbs(base.X_BS.p - Vec3(0.0, 0.0, 0.5 * (0.1935 - 0.09))), kTol);
  EXPECT_LT(MaxAbs(base.half_extents - Vec3(0.5245, 0.16, 0.5 * (0.1935 + 0.09))), kTol);
  EXPECT_LT(MaxAbs(base.X_BS.R - Mat3::Identity()), kTol);
  double worst = MaxAbs(base.half_extents - builtin.collision_shapes[0].half_extents);
  worst = std::max(worst, MaxAbs(base.X_BS.p - builtin.collision_shapes[0].X_BS.p));
  std::printf("base box: centre %s half extents %.6g %.6g %.6g (built-in 0 0 0 / %.6g %.6g %.6g)\n",
              "(0, 0, 0.05175)", base.half_extents.x(), base.half_extents.y(),
              base.half_extents.z(), builtin.collision_shapes[0].half_extents.x(),
              builtin.collision_shapes[0].half_extents.y(),
              builtin.collision_shapes[0].half_extents.z());
  for (int l = 0; l < kNumLegs; ++l) {
    const double sx = l < 2 ? 1.0 : -1.0;
    const double sy = l % 2 == 0 ? 1.0 : -1.0;
    // Thigh: the structural box 0.075 x 0.06 x 0.282627 at (0, +-0.03, -0.1413135), as a capsule
    // along z of radius 0.0375 spanning the box's length.
    const CollisionShape& thigh = m.collision_shapes[1 + 2 * l];
    EXPECT_EQ(thigh.type, CollisionShape::Type::kCapsule);
    EXPECT_EQ(thigh.body, 1 + 3 * l + 1);
    EXPECT_LT(MaxAbs(thigh.X_BS.p - Vec3(0.0, sy * 0.03, -0.1413135)), kTol);
    EXPECT_NEAR(std::abs(thigh.X_BS.R.col(2).z()), 1.0, kTol);
    EXPECT_NEAR(thigh.radius, 0.0375, kTol);
    EXPECT_NEAR(thigh.half_length, 0.1413135 - 0.0375, kTol);
    // Shank: the foot adapter cylinder (radius 0.0175, length 0.282504, centre 0.168985 above the
    // FOOT origin at z -0.33797) as a capsule, cut where it would reach into the foot sphere
    // (centre z -0.31547, radius 0.03): its segment runs from z -0.31547 + 0.0475 to
    // -0.168985 + 0.141252 - 0.0175.
    const CollisionShape& shank = m.collision_shapes[2 + 2 * l];
    const double z_lo = -0.31547 + 0.0475, z_hi = -0.168985 + 0.141252 - 0.0175;
    EXPECT_EQ(shank.type, CollisionShape::Type::kCapsule);
    EXPECT_EQ(shank.body, 1 + 3 * l + 2);
    EXPECT_LT(MaxAbs(shank.X_BS.p - Vec3(sx * 0.08795, sy * 0.01305, 0.5 * (z_lo + z_hi))), kTol);
    EXPECT_NEAR(std::abs(shank.X_BS.R.col(2).z()), 1.0, kTol);
    EXPECT_NEAR(shank.radius, 0.0175, kTol);
    EXPECT_NEAR(shank.half_length, 0.5 * (z_hi - z_lo), kTol);
    for (int s : {1 + 2 * l, 2 + 2 * l}) {
      const CollisionShape& a = m.collision_shapes[s];
      const CollisionShape& b = builtin.collision_shapes[s];
      worst = std::max({worst, MaxAbs(a.X_BS.p - b.X_BS.p), std::abs(a.radius - b.radius),
                        std::abs(a.half_length - b.half_length)});
    }
  }
  const CollisionShape& t = m.collision_shapes[1];
  const CollisionShape& s = m.collision_shapes[2];
  std::printf(
      "LF thigh capsule z %.7g r %.6g half %.7g (built-in %.6g %.6g %.6g); LF shank z %.7g r %.6g "
      "half %.7g (built-in %.6g %.6g %.6g); largest shape deviation from the built-in %.4g m\n",
      t.X_BS.p.z(), t.radius, t.half_length, builtin.collision_shapes[1].X_BS.p.z(),
      builtin.collision_shapes[1].radius, builtin.collision_shapes[1].half_length, s.X_BS.p.z(),
      s.radius, s.half_length, builtin.collision_shapes[2].X_BS.p.z(),
      builtin.collision_shapes[2].radius, builtin.collision_shapes[2].half_length, worst);
}

// A foot sphere clear of the shank's capsule leaves the capsule whole: the adapter cylinder's
// length (half 0.141252 - 0.0175) around its centre.
TEST(UrdfImportTest, ShankCapsuleIsCutOnlyWhereItMeetsTheFoot) {
  const Model m = ImportUrdfString(EditLink(AnymalUrdf(), "LF_FOOT", "<origin xyz=\"0 0 0.0225\"/>",
                                            "<origin xyz=\"0 0 -0.2\"/>"),
                                   "low_foot.urdf");
  const CollisionShape& shank = m.collision_shapes[2];
  EXPECT_NEAR(shank.half_length, 0.141252 - 0.0175, kTol);
  EXPECT_LT(MaxAbs(shank.X_BS.p - Vec3(0.08795, 0.01305, -0.168985)), kTol);
  EXPECT_LT(MaxAbs(m.foot_offset[0] - Vec3(0.08795, 0.01305, -0.33797 - 0.2)), kTol);
}

// Rotation of a URDF <origin> (missing parts are identity).
Transform ReadOrigin(const TiXmlElement* element) {
  Transform X;
  const TiXmlElement* origin = element->FirstChildElement("origin");
  if (origin == nullptr) return X;
  double r = 0, p = 0, y = 0;
  if (const char* xyz = origin->Attribute("xyz")) {
    std::istringstream(xyz) >> X.p.x() >> X.p.y() >> X.p.z();
  }
  if (const char* rpy = origin->Attribute("rpy")) std::istringstream(rpy) >> r >> p >> y;
  X.R = (Eigen::AngleAxisd(y, Vec3::UnitZ()) * Eigen::AngleAxisd(p, Vec3::UnitY()) *
         Eigen::AngleAxisd(r, Vec3::UnitX()))
            .toRotationMatrix();
  return X;
}

std::string Triple(const Vec3& v) {
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "%.17g %.17g %.17g", v.x(), v.y(), v.z());
  return buffer;
}

void WriteOrigin(TiXmlElement* element, const Transform& X) {
  TiXmlElement* origin = element->FirstChildElement("origin");
  if (origin == nullptr) {
    origin = element->InsertEndChild(TiXmlElement("origin"))->ToElement();
  }
  const Vec3 ypr = X.R.eulerAngles(2, 1, 0);  // R = Rz(yaw) Ry(pitch) Rx(roll)
  origin->SetAttribute("xyz", Triple(X.p));
  origin->SetAttribute("rpy", Triple(Vec3(ypr[2], ypr[1], ypr[0])));
}

// The same robot with every joint's frame (and so its child link's frame) rotated by a random
// rotation Q: joint origin R -> R Q, axis a -> Q^T a, and everything expressed in the child link
// (its inertial, collision and visual origins, its child joints' origins) X -> Q^T X.
std::string RotateJointFrames(const std::string& text, std::mt19937_64* rng) {
  TiXmlDocument doc;
  doc.Parse(text.c_str());
  EXPECT_FALSE(doc.Error());
  TiXmlElement* robot = doc.RootElement();
  std::normal_distribution<double> normal;
  for (TiXmlElement* joint = robot->FirstChildElement("joint"); joint != nullptr;
       joint = joint->NextSiblingElement("joint")) {
    const Mat3 Q = Eigen::Quaterniond(normal(*rng), normal(*rng), normal(*rng), normal(*rng))
                       .normalized()
                       .toRotationMatrix();
    Transform X = ReadOrigin(joint);
    X.R = X.R * Q;
    WriteOrigin(joint, X);
    if (TiXmlElement* axis = joint->FirstChildElement("axis")) {
      Vec3 a;
      std::istringstream(axis->Attribute("xyz")) >> a.x() >> a.y() >> a.z();
      axis->SetAttribute("xyz", Triple(Q.transpose() * a));
    }
    const std::string child = joint->FirstChildElement("child")->Attribute("link");
    const Transform X_QT{Q.transpose(), Vec3::Zero()};
    for (TiXmlElement* link = robot->FirstChildElement("link"); link != nullptr;
         link = link->NextSiblingElement("link")) {
      if (link->Attribute("name") != child) continue;
      for (TiXmlElement* part = link->FirstChildElement(); part != nullptr;
           part = part->NextSiblingElement()) {
        WriteOrigin(part, X_QT * ReadOrigin(part));
      }
    }
    for (TiXmlElement* other = robot->FirstChildElement("joint"); other != nullptr;
         other = other->NextSiblingElement("joint")) {
      if (other->FirstChildElement("parent")->Attribute("link") == child) {
        WriteOrigin(other, X_QT * ReadOrigin(other));
      }
    }
  }
  TiXmlPrinter printer;
  doc.Accept(&printer);
  return printer.CStr();
}

// Renamed legs: no LF/RF/LH/RH prefixes, and an alphabetical order that is not the leg order.
std::string RenameLegs(std::string text) {
  const std::vector<std::pair<std::string, std::string>> names = {
      {"LF_", "d_"}, {"RF_", "c_"}, {"LH_", "b_"}, {"RH_", "a_"}};
  for (const auto& [from, to] : names) {
    for (size_t pos = text.find(from); pos != std::string::npos; pos = text.find(from, pos)) {
      text.replace(pos, from.size(), to);
    }
  }
  return text;
}

// Rotated joint and link frames (so no URDF joint axis is a frame axis and every inertia and
// collision primitive is rotated) and renamed legs (ordered by hip position) describe the same
// robot: the same model to 1e-9, and the same collision shapes.
TEST(UrdfImportTest, RotatedAndRenamedVariantGivesTheSameModel) {
  std::mt19937_64 rng(17);
  const std::string variant = RotateJointFrames(RenameLegs(AnymalUrdf()), &rng);
  ASSERT_EQ(variant.find("LF_"), std::string::npos);
  const Model rotated = ImportUrdfString(variant, "rotated_renamed.urdf");
  const Model plain = ImportUrdf(kUrdfPath);
  ExpectSameModel(rotated, AnymalC(), "rotated + renamed variant vs AnymalC()");
  const std::array<const char*, kNumLegs> prefixes = {"d_", "c_", "b_", "a_"};
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_EQ(rotated.joint_names[j], prefixes[j / 3] + plain.joint_names[j].substr(3));
  }
  double worst = 0.0;
  for (size_t i = 0; i < plain.collision_shapes.size(); ++i) {
    const CollisionShape& a = rotated.collision_shapes[i];
    const CollisionShape& b = plain.collision_shapes[i];
    worst = std::max({worst, MaxAbs(a.X_BS.p - b.X_BS.p), MaxAbs(a.X_BS.R - b.X_BS.R),
                      std::abs(a.radius - b.radius), std::abs(a.half_length - b.half_length),
                      MaxAbs(a.half_extents - b.half_extents)});
  }
  std::printf("rotated variant: largest collision-shape deviation %.3g\n", worst);
  EXPECT_LT(worst, kTol);
}

// A joint axis that is not along a frame axis is rotated into the base frame and normalised.
TEST(UrdfImportTest, TiltedAxisIsRotatedIntoTheBaseFrame) {
  const std::string text =
      EditJoint(AnymalUrdf(), "LF_HAA", "<axis xyz=\"1 0 0\"/>", "<axis xyz=\"2 0 1\"/>");
  const Model m = ImportUrdfString(text, "tilted.urdf");
  // The LF_HAA joint frame is the base rotated by roll 2.61799387799 (joint base_LF_HAA).
  const Vec3 expected =
      engine::AxisAngle(Vec3::UnitX(), 2.61799387799) * Vec3(2.0, 0.0, 1.0).normalized();
  EXPECT_LT(MaxAbs(m.joint_axis[0] - expected), 1e-12);
  EXPECT_GT(std::abs(m.joint_axis[0].z()), 0.2);
  EXPECT_LT(MaxAbs(m.joint_axis[3] - Vec3::UnitX()), 1e-12);  // RF_HAA untouched
}

// Continuous joints import with unbounded position limits.
TEST(UrdfImportTest, ContinuousJointHasNoPositionLimits) {
  const Model m = ImportUrdfString(
      EditJoint(AnymalUrdf(), "LF_KFE", "type=\"revolute\"", "type=\"continuous\""),
      "continuous.urdf");
  EXPECT_EQ(m.q_lower[2], -std::numeric_limits<double>::infinity());
  EXPECT_EQ(m.q_upper[2], std::numeric_limits<double>::infinity());
  EXPECT_EQ(m.torque_limit[2], 80.0);
  EXPECT_EQ(m.q_stand[2], -0.8);
}

// Damping and limits are read from the file.
TEST(UrdfImportTest, ReadsDampingEffortAndVelocity) {
  std::string text = EditJoint(AnymalUrdf(), "RH_KFE", "damping=\"0.0\"", "damping=\"0.25\"");
  text = EditJoint(text, "RH_KFE", "effort=\"80.0\"", "effort=\"60.5\"");
  text = EditJoint(text, "RH_KFE", "velocity=\"7.5\"", "velocity=\"9.25\"");
  const Model m = ImportUrdfString(text, "damped.urdf");
  EXPECT_EQ(m.damping[11], 0.25);
  EXPECT_EQ(m.torque_limit[11], 60.5);
  EXPECT_EQ(m.velocity_limit[11], 9.25);
  EXPECT_EQ(m.damping[10], 0.0);
}

TEST(UrdfImportErrorTest, UnreadableFile) {
  const std::string missing = "/nonexistent/dir/robot.urdf";
  try {
    ImportUrdf(missing);
    ADD_FAILURE() << "no error";
  } catch (const UrdfImportError& e) {
    EXPECT_NE(std::string(e.what()).find(missing + ": cannot open"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ImportUrdf(SPRINGBOK_TEST_DATA_DIR), UrdfImportError);  // a directory
}

TEST(UrdfImportErrorTest, NotXmlOrNotUrdf) {
  ExpectError("", {"not well-formed XML"});
  ExpectError(AnymalUrdf().substr(0, 20000), {"not well-formed XML"});
  ExpectError(ReplaceOnce(AnymalUrdf(), "<link name=\"LF_HIP\">", "<link name=\"LF_HIP\" <>"),
              {"not well-formed XML (line 633"});
  ExpectError("<?xml version=\"1.0\"?><sdf version=\"1.6\"/>", {"<sdf>", "expected <robot>"});
  ExpectError("<robot name=\"r\"><link name=\"a\"/><link name=\"a\"/></robot>",
              {"urdfdom rejected", "not unique"});
}

// TinyXML parses recursively: 200k nested elements overflowed the stack (a segfault) before the
// depth check. Depth up to the limit, with comments, CDATA and quoted '>' around, still parses.
TEST(UrdfImportErrorTest, ElementsNestedTooDeep) {
  std::string deep = "<robot name=\"r\">";
  for (int k = 0; k < 200000; ++k) deep += "<a>";
  ExpectError(deep, {"nested more than 256 deep"});
  // A '/>' inside a quoted attribute does not close the element.
  std::string quoted = "<robot name=\"r\">";
  for (int k = 0; k < 300; ++k) quoted += "<a x=\"/>\">";
  ExpectError(quoted, {"nested more than 256 deep"});
  std::string nested;
  for (int k = 0; k < 250; ++k) nested += "<a x=\"1>2\"><!-- <b> --><![CDATA[<c>]]>";
  for (int k = 0; k < 250; ++k) nested += "</a>";
  // Past the depth check, urdfdom reads the model with the extra element ignored.
  EXPECT_NO_THROW(ImportUrdfString(AddBeforeRobotEnd(AnymalUrdf(), nested), "nested.urdf"));
}

TEST(UrdfImportErrorTest, JointOrFootKilometresAway) {
  ExpectError(EditJoint(AnymalUrdf(), "LF_KFE", "<origin rpy=\"0 0 0\" xyz=\"0 0 0\"/>",
                        "<origin rpy=\"0 0 0\" xyz=\"0 0 -1e6\"/>"),
              {"joint 'LF_KFE'", "1000000.285 m"});
}

TEST(UrdfImportErrorTest, WrongNumberOfMovingJoints) {
  ExpectError(EditJoint(AnymalUrdf(), "LF_KFE", "type=\"revolute\"", "type=\"fixed\""),
              {"11 moving"});
  ExpectError(
      "<robot name=\"brick\"><link name=\"base\"><inertial><mass value=\"1\"/><inertia "
      "ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>"
      "</robot>",
      {"0 moving"});
}

TEST(UrdfImportErrorTest, UnsupportedAndUnknownJointTypes) {
  ExpectError(EditJoint(AnymalUrdf(), "LF_KFE", "type=\"revolute\"", "type=\"prismatic\""),
              {"'LF_KFE'", "prismatic"});
  ExpectError(EditJoint(AnymalUrdf(), "RF_HFE", "type=\"revolute\"", "type=\"floating\""),
              {"'RF_HFE'", "floating"});
  ExpectError(EditJoint(AnymalUrdf(), "LH_HAA", "type=\"revolute\"", "type=\"planar\""),
              {"'LH_HAA'", "planar"});
  ExpectError(EditJoint(AnymalUrdf(), "RH_KFE", "type=\"revolute\"", "type=\"hinge\""),
              {"urdfdom rejected", "RH_KFE", "hinge"});
}

TEST(UrdfImportErrorTest, MovingBodyWithoutInertial) {
  // The body moved by LF_HAA lumps LF_HIP, LF_hip_fixed and the LF_HFE drive.
  std::string text = AnymalUrdf();
  for (const char* link : {"LF_HIP", "LF_hip_fixed", "LF_HFE"}) text = RemoveInertial(text, link);
  ExpectError(text, {"joint 'LF_HAA'", "no mass", "LF_hip_fixed"});
}

TEST(UrdfImportErrorTest, NonPositiveDefiniteInertia) {
  ExpectError(
      EditLink(AnymalUrdf(), "LF_thigh_fixed", "ixx=\"0.018644469\"", "ixx=\"-0.018644469\""),
      {"link 'LF_thigh_fixed'", "negative eigenvalue"});
  // Positive diagonal, but |ixy| > sqrt(ixx iyy).
  ExpectError(EditLink(AnymalUrdf(), "RH_shank_fixed", "ixy=\"2.142561e-05\"", "ixy=\"0.5\""),
              {"'RH_shank_fixed'", "negative eigenvalue"});
  // Positive definite, but no mass distribution has moments (0.019, 0.019, 1): I1 + I2 < I3.
  ExpectError(EditLink(AnymalUrdf(), "LF_thigh_fixed", "izz=\"0.002838361\"", "izz=\"1.0\""),
              {"joint 'LF_HFE'", "triangle inequality"});
}

TEST(UrdfImportErrorTest, NegativeOrNanMass) {
  ExpectError(
      EditLink(AnymalUrdf(), "LF_shank_fixed", "mass value=\"0.33742\"", "mass value=\"-0.33742\""),
      {"link 'LF_shank_fixed'", "mass -0.33742"});
  // urdfdom refuses to read "nan" as a number; the message still names the file and the link.
  ExpectError(
      EditLink(AnymalUrdf(), "LF_shank_fixed", "mass value=\"0.33742\"", "mass value=\"nan\""),
      {"urdfdom rejected", "LF_shank_fixed"});
}

TEST(UrdfImportErrorTest, LoopsAndLinksWithTwoParents) {
  const std::string extra =
      "<joint name=\"extra\" type=\"fixed\"><parent link=\"LF_FOOT\"/><child link=\"RF_HAA\"/>"
      "</joint>";
  ExpectError(AddBeforeRobotEnd(AnymalUrdf(), extra), {"link 'RF_HAA' has two parents", "loop"});
  const std::string detached =
      "<link name=\"ring_a\"/><link name=\"ring_b\"/>"
      "<joint name=\"ab\" type=\"fixed\"><parent link=\"ring_a\"/><child link=\"ring_b\"/></joint>"
      "<joint name=\"ba\" type=\"fixed\"><parent link=\"ring_b\"/><child link=\"ring_a\"/></joint>";
  ExpectError(AddBeforeRobotEnd(AnymalUrdf(), detached), {"'ring_a'", "loop"});
  const std::string closing =
      "<joint name=\"closing\" type=\"fixed\"><parent link=\"LF_FOOT\"/><child link=\"base\"/>"
      "</joint>";
  ExpectError(AddBeforeRobotEnd(AnymalUrdf(), closing), {"urdfdom rejected", "root"});
  const std::string self =
      "<joint name=\"self\" type=\"fixed\"><parent link=\"hatch\"/><child link=\"hatch\"/>"
      "</joint>";
  ExpectError(AddBeforeRobotEnd(AnymalUrdf(), self), {"'self'", "loop"});
}

TEST(UrdfImportErrorTest, LegsThatAreNotHaaHfeKfeChains) {
  // The RF leg hung from the LF foot: three hips on the base.
  ExpectError(EditJoint(AnymalUrdf(), "base_RF_HAA", "<parent link=\"base\"/>",
                        "<parent link=\"LF_FOOT\"/>"),
              {"3 moving joints", "attach to the base"});
  // The RF knee drive moved onto the LF thigh: LF's thigh carries two knees, RF's none.
  ExpectError(EditJoint(AnymalUrdf(), "RF_thigh_fixed_RF_KFE", "<parent link=\"RF_thigh_fixed\"/>",
                        "<parent link=\"LF_thigh_fixed\"/>"),
              {"not a chain HAA -> HFE -> KFE"});
}

TEST(UrdfImportErrorTest, TwoLegsInTheSamePlace) {
  // Renamed legs are placed by position; the LF hip moved to the right side collides with RF.
  ExpectError(EditJoint(RenameLegs(AnymalUrdf()), "base_d_HAA", "xyz=\"0.2999 0.104 0.0\"",
                        "xyz=\"0.2999 -0.104 0.0\""),
              {"RF position"});
}

TEST(UrdfImportErrorTest, MissingOrMismatchedFootSphere) {
  ExpectError(EditLink(AnymalUrdf(), "LF_FOOT", "<sphere radius=\"0.03\"/>",
                       "<box size=\"0.06 0.06 0.06\"/>"),
              {"leg LF", "'LF_KFE'", "sphere"});
  ExpectError(
      EditLink(AnymalUrdf(), "RH_FOOT", "<sphere radius=\"0.03\"/>", "<sphere radius=\"0.031\"/>"),
      {"radius 0.031", "leg RH"});
}

TEST(UrdfImportErrorTest, BadLimitsAndDamping) {
  ExpectError(EditJoint(AnymalUrdf(), "LF_HAA", "lower=\"-0.72\"", "lower=\"0.6\""),
              {"joint 'LF_HAA'", "lower 0.6"});
  ExpectError(EditJoint(AnymalUrdf(), "RF_KFE", "effort=\"80.0\"", "effort=\"0\""),
              {"joint 'RF_KFE'", "effort"});
  ExpectError(EditJoint(AnymalUrdf(), "LH_HFE", "velocity=\"7.5\"", "velocity=\"-7.5\""),
              {"joint 'LH_HFE'", "velocity"});
  ExpectError(EditJoint(AnymalUrdf(), "LH_KFE", "damping=\"0.0\"", "damping=\"-1\""),
              {"joint 'LH_KFE'", "damping -1"});
  ExpectError(EditJoint(AnymalUrdf(), "RH_HAA", "<axis xyz=\"-1 0 0\"/>", "<axis xyz=\"0 0 0\"/>"),
              {"joint 'RH_HAA'", "axis"});
}

// One mutation of the URDF text: a truncation, deleted, duplicated or swapped lines, numbers
// replaced by bad values, or a changed joint type.
std::string Mutate(const std::string& text, int kind, std::mt19937_64* rng) {
  auto uniform = [rng](size_t n) { return std::uniform_int_distribution<size_t>(0, n - 1)(*rng); };
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  auto join = [&lines] {
    std::string out;
    for (const std::string& line : lines) out += line + "\n";
    return out;
  };
  switch (kind) {
    case 0:
      return text.substr(0, uniform(text.size()));
    case 1: {
      const size_t at = uniform(lines.size());
      lines.erase(lines.begin() + at, lines.begin() + std::min(lines.size(), at + 1 + uniform(4)));
      return join();
    }
    case 2: {
      const size_t at = uniform(lines.size());
      lines.insert(lines.begin() + at, lines[at]);
      return join();
    }
    case 3: {
      std::swap(lines[uniform(lines.size())], lines[uniform(lines.size())]);
      return join();
    }
    case 4:
    case 5: {
      static const std::regex number("-?[0-9]+\\.?[0-9]*(e-?[0-9]+)?");
      static const std::vector<std::string> bad = {"nan", "-1",   "garbage", "0",   "1e308",
                                                   "inf", "-0.0", "1e-300",  "",    "-1e300",
                                                   "2 3", "0x10", "1e999",   "-nan"};
      std::string out = text;
      const int edits = kind == 4 ? 1 : 1 + static_cast<int>(uniform(8));
      for (int e = 0; e < edits; ++e) {
        std::vector<std::pair<size_t, size_t>> spans;
        for (auto it = std::sregex_iterator(out.begin(), out.end(), number);
             it != std::sregex_iterator(); ++it) {
          spans.emplace_back(it->position(), it->length());
        }
        const auto [pos, len] = spans[uniform(spans.size())];
        out.replace(pos, len, bad[uniform(bad.size())]);
      }
      return out;
    }
    default: {
      static const std::vector<std::string> types = {
          "fixed", "revolute", "continuous", "prismatic", "floating", "planar", "spring"};
      std::vector<size_t> at;
      for (size_t pos = text.find("type=\""); pos != std::string::npos;
           pos = text.find("type=\"", pos + 1)) {
        at.push_back(pos + 6);
      }
      std::string out = text;
      const size_t pos = at[uniform(at.size())];
      out.replace(pos, out.find('"', pos) - pos, types[uniform(types.size())]);
      return out;
    }
  }
}

// No input crashes the importer: each of 700 seeded mutations of the reference file either
// imports to a valid model or throws a std::exception.
TEST(UrdfImportFuzzTest, MutatedFilesImportOrThrow) {
  constexpr int kVariants = 700;
  std::mt19937_64 rng(20261213);
  int imported = 0, threw = 0;
  for (int v = 0; v < kVariants; ++v) {
    const std::string text = Mutate(AnymalUrdf(), v % 7, &rng);
    Model model;
    try {
      model = ImportUrdfString(text, "variant " + std::to_string(v));
    } catch (const UrdfImportError&) {
      ++threw;
      continue;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "variant " << v << " threw a non-UrdfImportError: " << e.what();
      continue;
    }
    EXPECT_NO_THROW(engine::Validate(model)) << "variant " << v;
    ++imported;
  }
  std::printf("fuzz: %d variants, %d imported, %d rejected with UrdfImportError\n", kVariants,
              imported, threw);
  EXPECT_EQ(imported + threw, kVariants);
  EXPECT_GT(imported, 0);
  EXPECT_GT(threw, 0);
}

}  // namespace
}  // namespace springbok::robots
