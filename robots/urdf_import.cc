#include "robots/urdf_import.h"

#include <console_bridge/console.h>
#include <tinyxml.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <vector>

namespace springbok::robots {
namespace {

using engine::CollisionShape;
using engine::Inertia;
using engine::kJointsPerLeg;
using engine::kNumJoints;
using engine::kNumLegs;
using engine::Mat3;
using engine::Transform;
using engine::Vec3;

constexpr std::array<const char*, kNumLegs> kLegNames = {"LF", "RF", "LH", "RH"};

[[noreturn]] void Fail(const std::string& source, const std::string& what) {
  throw UrdfImportError(source + ": " + what);
}

std::string Num(double x) {
  std::ostringstream out;
  out.precision(12);
  out << x;
  return out.str();
}

std::string Vec(const Vec3& v) {
  return "(" + Num(v.x()) + ", " + Num(v.y()) + ", " + Num(v.z()) + ")";
}

std::string Quoted(const std::string& name) { return "'" + name + "'"; }

// "'a', 'b', 'c'", at most the first six names.
std::string NameList(const std::vector<std::string>& names) {
  std::string out;
  for (size_t i = 0; i < names.size() && i < 6; ++i) out += (i ? ", " : "") + Quoted(names[i]);
  if (names.size() > 6) out += ", ... (" + std::to_string(names.size()) + " links)";
  return out;
}

// Collects urdfdom's console_bridge error messages during one parse, so that they go into the
// exception instead of stderr; its warnings (about visuals and materials, which are not imported)
// are dropped. The handler is process-global, so a parse holds ParseMutex() while it is installed.
class LogCapture : public console_bridge::OutputHandler {
 public:
  LogCapture() : previous_(console_bridge::getOutputHandler()) {
    console_bridge::useOutputHandler(this);
  }
  ~LogCapture() override { console_bridge::useOutputHandler(previous_); }
  LogCapture(const LogCapture&) = delete;
  LogCapture& operator=(const LogCapture&) = delete;

  void log(const std::string& text, console_bridge::LogLevel level, const char* /*filename*/,
           int /*line*/) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_ERROR) {
      errors_ += (errors_.empty() ? "" : "; ") + text;
    }
  }
  const std::string& errors() const { return errors_; }

 private:
  console_bridge::OutputHandler* previous_;
  std::string errors_;
};

std::mutex& ParseMutex() {
  static std::mutex mutex;
  return mutex;
}

// Joints and feet farther than this from their parent body's origin are refused (m).
constexpr double kMaxRobotExtent = 10.0;

// Elements nested deeper than this are refused before parsing: TinyXML parses recursively, and
// a file of a few hundred thousand nested elements overflows the stack (a URDF nests 4 deep).
constexpr int kMaxXmlDepth = 256;

// Whether the elements of `xml` nest deeper than `limit`: a scan of the tags (comments, CDATA,
// declarations and quoted attribute values skipped), which stops at the first level past it.
bool NestsDeeperThan(const std::string& xml, int limit) {
  int depth = 0;
  std::size_t i = 0;
  const auto skip_past = [&](const char* end) {
    const std::size_t k = xml.find(end, i);
    i = k == std::string::npos ? xml.size() : k + std::strlen(end);
  };
  while ((i = xml.find('<', i)) != std::string::npos) {
    if (xml.compare(i, 4, "<!--") == 0) {
      skip_past("-->");
    } else if (xml.compare(i, 9, "<![CDATA[") == 0) {
      skip_past("]]>");
    } else if (xml.compare(i, 2, "<?") == 0) {
      skip_past("?>");
    } else if (xml.compare(i, 2, "<!") == 0 || xml.compare(i, 2, "</") == 0) {
      if (xml[i + 1] == '/') --depth;
      skip_past(">");
    } else {  // an opening tag, up to its '>' outside quotes
      char quote = 0;
      std::size_t k = i + 1;
      for (; k < xml.size(); ++k) {
        const char c = xml[k];
        if (quote != 0) {
          if (c == quote) quote = 0;
        } else if (c == '"' || c == '\'') {
          quote = c;
        } else if (c == '>') {
          break;
        }
      }
      if (k < xml.size() && xml[k - 1] != '/' && ++depth > limit) return true;
      i = k + 1;
    }
  }
  return false;
}

// Well-formedness first (TinyXML, which urdfdom uses underneath, gives the line), then urdfdom.
urdf::ModelInterfaceSharedPtr Parse(const std::string& xml, const std::string& source) {
  if (NestsDeeperThan(xml, kMaxXmlDepth)) {
    Fail(source, "elements nested more than " + std::to_string(kMaxXmlDepth) +
                     " deep: not a URDF (and too deep to parse)");
  }
  TiXmlDocument doc;
  doc.Parse(xml.c_str());
  if (doc.Error()) {
    // TinyXML knows the place of most errors, but not of a file that ends too early.
    const std::string where = doc.ErrorRow() > 0
                                  ? " (line " + std::to_string(doc.ErrorRow()) + ", column " +
                                        std::to_string(doc.ErrorCol()) + ")"
                                  : "";
    Fail(source, "not well-formed XML" + where + ": " + doc.ErrorDesc());
  }
  const TiXmlElement* root = doc.RootElement();
  if (root == nullptr || std::string(root->Value()) != "robot") {
    Fail(source, std::string("not a URDF: the root element is <") + (root ? root->Value() : "") +
                     ">, expected <robot>");
  }
  const std::lock_guard<std::mutex> lock(ParseMutex());
  LogCapture capture;
  urdf::ModelInterfaceSharedPtr model;
  try {
    model = urdf::parseURDF(xml);
  } catch (const std::exception& e) {
    Fail(source, std::string("urdfdom rejected the URDF: ") + e.what());
  }
  // urdfdom logs some errors and carries on (a mass "nan" is logged, then read as 0): any logged
  // error rejects the file.
  if (!model || !capture.errors().empty()) {
    Fail(source,
         "urdfdom rejected the URDF: " +
             (capture.errors().empty() ? std::string("no reason given") : capture.errors()));
  }
  return model;
}

Transform ToTransform(const urdf::Pose& pose) {
  const urdf::Rotation& r = pose.rotation;
  Transform X;
  X.R = Eigen::Quaterniond(r.w, r.x, r.y, r.z).normalized().toRotationMatrix();
  X.p = Vec3(pose.position.x, pose.position.y, pose.position.z);
  return X;
}

const char* JointTypeName(int type) {
  switch (type) {
    case urdf::Joint::REVOLUTE:
      return "revolute";
    case urdf::Joint::CONTINUOUS:
      return "continuous";
    case urdf::Joint::PRISMATIC:
      return "prismatic";
    case urdf::Joint::FLOATING:
      return "floating";
    case urdf::Joint::PLANAR:
      return "planar";
    case urdf::Joint::FIXED:
      return "fixed";
    default:
      return "unknown";
  }
}

// A moving joint found while walking the tree, with the body it moves (discovery order).
struct MovingJoint {
  urdf::JointConstSharedPtr joint;
  int parent_body = 0;  // 0: the base, i + 1: the body of moving joint i
  Transform X_BJ;       // joint frame in the base frame at q = 0
};

// The tree at q = 0: every link's pose in the base (root) frame and the body it is lumped into.
struct Tree {
  std::vector<urdf::LinkConstSharedPtr> links;  // root first, parents before children
  std::vector<Transform> X_BL;                  // pose of each link in the base frame
  std::vector<int> body;                        // body of each link (discovery numbering)
  std::vector<MovingJoint> moving;
};

Tree WalkTree(const urdf::ModelInterface& urdf_model, const std::string& source) {
  // urdfdom accepts a link that is the child of two joints (it keeps the last): that is a loop.
  std::map<std::string, std::string> parent_joint;
  for (const auto& [name, joint] : urdf_model.joints_) {
    if (joint->parent_link_name == joint->child_link_name) {
      Fail(source, "joint " + Quoted(name) + " connects link " + Quoted(joint->child_link_name) +
                       " to itself (a loop)");
    }
    const auto [it, inserted] = parent_joint.emplace(joint->child_link_name, name);
    if (!inserted) {
      Fail(source, "link " + Quoted(joint->child_link_name) + " has two parents, joints " +
                       Quoted(it->second) + " and " + Quoted(name) +
                       " (a loop; a URDF must be a tree)");
    }
  }
  Tree tree;
  const urdf::LinkConstSharedPtr root = urdf_model.getRoot();
  if (!root) Fail(source, "no root link");
  tree.links.push_back(root);
  tree.X_BL.push_back(Transform::Identity());
  tree.body.push_back(0);
  std::set<std::string> seen = {root->name};
  for (size_t i = 0; i < tree.links.size(); ++i) {
    const urdf::LinkConstSharedPtr link = tree.links[i];
    for (const urdf::JointSharedPtr& joint : link->child_joints) {
      const urdf::LinkConstSharedPtr child = urdf_model.getLink(joint->child_link_name);
      if (!child || !seen.insert(child->name).second) {
        Fail(source, "joint " + Quoted(joint->name) + " closes a loop at link " +
                         Quoted(joint->child_link_name));
      }
      const Transform X_BC = tree.X_BL[i] * ToTransform(joint->parent_to_joint_origin_transform);
      if (!X_BC.R.allFinite() || !X_BC.p.allFinite()) {
        Fail(source, "joint " + Quoted(joint->name) + " has a non-finite <origin>");
      }
      int body = tree.body[i];
      switch (joint->type) {
        case urdf::Joint::FIXED:
          break;
        case urdf::Joint::REVOLUTE:
        case urdf::Joint::CONTINUOUS:
          tree.moving.push_back({joint, tree.body[i], X_BC});
          body = static_cast<int>(tree.moving.size());
          break;
        default:
          Fail(source, "joint " + Quoted(joint->name) + " has type " + JointTypeName(joint->type) +
                           "; only revolute, continuous and fixed joints are supported");
      }
      tree.links.push_back(child);
      tree.X_BL.push_back(X_BC);
      tree.body.push_back(body);
    }
  }
  if (tree.links.size() != urdf_model.links_.size()) {
    for (const auto& [name, link] : urdf_model.links_) {
      if (!seen.count(name)) {
        Fail(source, "link " + Quoted(name) + " is not connected to the root link " +
                         Quoted(root->name) + ": it lies on (or hangs from) a loop of joints");
      }
    }
  }
  return tree;
}

// The four legs as discovery indices of their HAA, HFE, KFE joints, in the order LF, RF, LH, RH.
using Legs = std::array<std::array<int, kJointsPerLeg>, kNumLegs>;

// LF/RF/LH/RH from a name that starts with one of them followed by a non-letter; -1 otherwise.
int SlotFromName(const std::string& name) {
  if (name.size() < 2 || (name.size() > 2 && std::isalpha(static_cast<unsigned char>(name[2])))) {
    return -1;
  }
  const std::string prefix = {static_cast<char>(std::toupper(static_cast<unsigned char>(name[0]))),
                              static_cast<char>(std::toupper(static_cast<unsigned char>(name[1])))};
  for (int l = 0; l < kNumLegs; ++l) {
    if (prefix == kLegNames[l]) return l;
  }
  return -1;
}

Legs FindLegs(const Tree& tree, const std::string& source) {
  const int n = static_cast<int>(tree.moving.size());
  if (n != kNumJoints) {
    Fail(source, "the robot has " + std::to_string(n) +
                     " moving (revolute or continuous) joints; a quadruped of four HAA-HFE-KFE "
                     "legs has 12");
  }
  std::vector<std::vector<int>> children(n + 1);  // moving joints carried by each body
  for (int i = 0; i < n; ++i) children[tree.moving[i].parent_body].push_back(i);
  const std::vector<int>& hips = children[0];
  if (hips.size() != kNumLegs) {
    std::vector<std::string> names;
    for (int i : hips) names.push_back(tree.moving[i].joint->name);
    Fail(source, std::to_string(hips.size()) + " moving joints (" + NameList(names) +
                     ") attach to the base (the root link and the links fixed to it); a "
                     "quadruped has 4 hips");
  }
  std::vector<std::array<int, kJointsPerLeg>> chains;
  for (int hip : hips) {
    std::array<int, kJointsPerLeg> chain = {hip, -1, -1};
    for (int k = 1; k <= kJointsPerLeg; ++k) {
      const std::vector<int>& next = children[chain[k - 1] + 1];
      const size_t expected = k < kJointsPerLeg ? 1 : 0;
      if (next.size() != expected) {
        Fail(source, "the leg of hip joint " + Quoted(tree.moving[hip].joint->name) +
                         " is not a chain HAA -> HFE -> KFE: the body moved by joint " +
                         Quoted(tree.moving[chain[k - 1]].joint->name) + " carries " +
                         std::to_string(next.size()) + " moving joints (expected " +
                         std::to_string(expected) + ")");
      }
      if (k < kJointsPerLeg) chain[k] = next[0];
    }
    chains.push_back(chain);
  }
  // Slots by name prefix when all four are named LF/RF/LH/RH, else by the hip position.
  std::array<int, kNumLegs> slot;
  bool by_name = true;
  std::set<int> named;
  for (int l = 0; l < kNumLegs; ++l) {
    slot[l] = SlotFromName(tree.moving[chains[l][0]].joint->name);
    by_name = by_name && slot[l] >= 0 && named.insert(slot[l]).second;
  }
  if (!by_name) {
    for (int l = 0; l < kNumLegs; ++l) {
      const MovingJoint& hip = tree.moving[chains[l][0]];
      const Vec3& p = hip.X_BJ.p;
      if (std::abs(p.x()) < 1e-9 || std::abs(p.y()) < 1e-9) {
        Fail(source, "hip joint " + Quoted(hip.joint->name) + " is at " + Vec(p) +
                         " in the base frame: cannot tell front (x > 0) from hind or left (y > 0) "
                         "from right, and its name does not start with LF/RF/LH/RH");
      }
      slot[l] = (p.x() > 0.0 ? 0 : 2) + (p.y() > 0.0 ? 0 : 1);
    }
  }
  Legs legs;
  std::array<int, kNumLegs> owner = {-1, -1, -1, -1};
  for (int l = 0; l < kNumLegs; ++l) {
    if (owner[slot[l]] >= 0) {
      Fail(source, "hip joints " + Quoted(tree.moving[chains[owner[slot[l]]][0]].joint->name) +
                       " and " + Quoted(tree.moving[chains[l][0]].joint->name) +
                       " are both in the " + kLegNames[slot[l]] + " position");
    }
    owner[slot[l]] = l;
    legs[slot[l]] = chains[l];
  }
  return legs;
}

// The inertia of one link's <inertial> about the body origin p_BO, in base-aligned axes.
Inertia LinkInertia(const urdf::Link& link, const Transform& X_BL, const Vec3& p_BO,
                    const std::string& source) {
  const urdf::Inertial& in = *link.inertial;
  const std::string where = "link " + Quoted(link.name) + ": ";
  if (!std::isfinite(in.mass) || in.mass < 0.0) {
    Fail(source, where + "mass " + Num(in.mass) + " (must be finite and >= 0)");
  }
  Mat3 I_c;
  I_c << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
  if (!I_c.allFinite()) Fail(source, where + "non-finite <inertia>");
  // A fixed part may be semi-definite (a rod, or a rounded-off matrix such as ANYmal C's hatch
  // with every entry 0.001): allowed up to rounding; the lumped body must be definite.
  const Vec3 lambda = Eigen::SelfAdjointEigenSolver<Mat3>(I_c).eigenvalues();
  if (lambda.minCoeff() < -1e-9 * lambda.cwiseAbs().maxCoeff()) {
    Fail(source, where + "the <inertia> has a negative eigenvalue " + Num(lambda.minCoeff()) +
                     " (it must be positive semi-definite)");
  }
  Transform X_OI = X_BL * ToTransform(in.origin);
  X_OI.p -= p_BO;
  return engine::Act(X_OI, Inertia::FromMassComInertia(in.mass, Vec3::Zero(), I_c));
}

// A collision primitive in its body's frame.
struct Primitive {
  enum class Kind { kBox, kCylinder, kSphere };
  Kind kind = Kind::kBox;
  Transform X_OP;            // pose in the body frame
  Vec3 half = Vec3::Zero();  // box half extents
  double radius = 0.0;       // cylinder, sphere
  double half_length = 0.0;  // cylinder: half its length along its z axis
  double LargestDimension() const {
    switch (kind) {
      case Kind::kBox:
        return 2.0 * half.maxCoeff();
      case Kind::kCylinder:
        return 2.0 * std::max(half_length, radius);
      default:
        return 2.0 * radius;
    }
  }
};

void AddPrimitives(const urdf::Link& link, const Transform& X_BL, const Vec3& p_BO,
                   const std::string& source, std::vector<Primitive>* out) {
  for (const urdf::CollisionSharedPtr& collision : link.collision_array) {
    if (!collision || !collision->geometry) continue;
    Primitive prim;
    prim.X_OP = X_BL * ToTransform(collision->origin);
    prim.X_OP.p -= p_BO;
    const urdf::Geometry& geometry = *collision->geometry;
    Vec3 dims;
    if (geometry.type == urdf::Geometry::BOX) {
      const urdf::Vector3& d = static_cast<const urdf::Box&>(geometry).dim;
      prim.kind = Primitive::Kind::kBox;
      prim.half = 0.5 * Vec3(d.x, d.y, d.z);
      dims = prim.half;
    } else if (geometry.type == urdf::Geometry::CYLINDER) {
      const auto& cylinder = static_cast<const urdf::Cylinder&>(geometry);
      prim.kind = Primitive::Kind::kCylinder;
      prim.radius = cylinder.radius;
      prim.half_length = 0.5 * cylinder.length;
      dims = Vec3(prim.radius, prim.radius, prim.half_length);
    } else if (geometry.type == urdf::Geometry::SPHERE) {
      prim.kind = Primitive::Kind::kSphere;
      prim.radius = static_cast<const urdf::Sphere&>(geometry).radius;
      dims = Vec3::Constant(prim.radius);
    } else {
      continue;  // meshes are not collision primitives
    }
    if (!dims.allFinite() || !(dims.minCoeff() > 0.0)) {
      Fail(source, "link " + Quoted(link.name) + ": collision primitive with size " +
                       Vec(2.0 * dims) + " (must be finite and > 0)");
    }
    out->push_back(prim);
  }
}

// Base-frame axis-aligned bounding box of the primitives, as a box shape.
CollisionShape BoundingBox(const std::vector<Primitive>& prims, int body) {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  Vec3 hi = -lo;
  for (const Primitive& prim : prims) {
    const Mat3& R = prim.X_OP.R;
    Vec3 extent;
    if (prim.kind == Primitive::Kind::kBox) {
      extent = R.cwiseAbs() * prim.half;
    } else if (prim.kind == Primitive::Kind::kCylinder) {
      // Along axis i: the axis' projection |a_i| h plus the end discs' r sqrt(1 - a_i^2).
      const Vec3 a = R.col(2);
      for (int i = 0; i < 3; ++i) {
        extent[i] = std::abs(a[i]) * prim.half_length +
                    prim.radius * std::sqrt(std::max(0.0, 1.0 - a[i] * a[i]));
      }
    } else {
      extent = Vec3::Constant(prim.radius);
    }
    lo = lo.cwiseMin(prim.X_OP.p - extent);
    hi = hi.cwiseMax(prim.X_OP.p + extent);
  }
  CollisionShape box;
  box.type = CollisionShape::Type::kBox;
  box.body = body;
  box.X_BS.p = 0.5 * (lo + hi);
  box.half_extents = 0.5 * (hi - lo);
  return box;
}

// The capsule of a primitive: its z axis along the primitive's long direction.
CollisionShape Capsule(const Primitive& prim, int body) {
  CollisionShape capsule;
  capsule.type = CollisionShape::Type::kCapsule;
  capsule.body = body;
  capsule.X_BS = prim.X_OP;
  double half_span = 0.0;  // half the primitive's length along the capsule axis
  if (prim.kind == Primitive::Kind::kBox) {
    int k = 0;
    prim.half.maxCoeff(&k);
    // A cyclic permutation (a proper rotation) taking the shape's z axis to box axis k.
    Mat3 P = Mat3::Zero();
    for (int c = 0; c < 3; ++c) P((k + 1 + c) % 3, c) = 1.0;
    capsule.X_BS.R = prim.X_OP.R * P;
    capsule.radius = std::max(prim.half[(k + 1) % 3], prim.half[(k + 2) % 3]);
    half_span = prim.half[k];
  } else if (prim.kind == Primitive::Kind::kCylinder) {
    capsule.radius = prim.radius;
    half_span = prim.half_length;
  } else {
    capsule.radius = prim.radius;
    half_span = prim.radius;
  }
  capsule.half_length = std::max(half_span - capsule.radius, 0.0);
  return capsule;
}

// Shortens the capsule segment at the foot end so that the capsule stays out of the foot sphere
// (centre p_foot, radius r_foot); false if no part of it stays out.
bool ClearOfFoot(const Vec3& p_foot, double r_foot, CollisionShape* capsule) {
  const Vec3 u = capsule->X_BS.R.col(2);
  const Vec3 d = p_foot - capsule->X_BS.p;
  const double s0 = u.dot(d);  // axis parameter of the point nearest the foot centre
  const double clearance = r_foot + capsule->radius;
  const double gap2 = clearance * clearance - (d.squaredNorm() - s0 * s0);
  if (gap2 <= 0.0) return true;
  const double w = std::sqrt(gap2);  // the segment must avoid (s0 - w, s0 + w)
  const double h = capsule->half_length;
  if (s0 + w <= -h || s0 - w >= h) return true;  // that interval misses the segment
  const double below = (s0 - w) - (-h);          // length of [-h, s0 - w]
  const double above = h - (s0 + w);             // length of [s0 + w, h]
  if (std::max(below, above) <= 0.0) return false;
  const double t0 = below > above ? -h : s0 + w;
  const double t1 = below > above ? s0 - w : h;
  capsule->X_BS.p += 0.5 * (t0 + t1) * u;
  capsule->half_length = 0.5 * (t1 - t0);
  return true;
}

}  // namespace

engine::Model ImportUrdfString(const std::string& xml, const std::string& source_name) {
  const std::string& source = source_name;
  const urdf::ModelInterfaceSharedPtr urdf_model = Parse(xml, source);
  const Tree tree = WalkTree(*urdf_model, source);
  const Legs legs = FindLegs(tree, source);

  // Discovery body numbering -> model body index (0 base, 1 + j for joint j).
  std::vector<int> model_body(tree.moving.size() + 1, 0);
  for (int l = 0; l < kNumLegs; ++l) {
    for (int k = 0; k < kJointsPerLeg; ++k) model_body[legs[l][k] + 1] = 1 + 3 * l + k;
  }
  engine::Model model;
  model.name = urdf_model->getName();
  std::array<Vec3, engine::kNumBodies> p_BO;  // body frame origins in the base frame
  p_BO[0].setZero();
  for (int l = 0; l < kNumLegs; ++l) {
    for (int k = 0; k < kJointsPerLeg; ++k) p_BO[1 + 3 * l + k] = tree.moving[legs[l][k]].X_BJ.p;
  }

  // Bodies: lumped inertias and collision primitives.
  std::array<std::vector<std::string>, engine::kNumBodies> body_links;
  std::array<std::vector<Primitive>, engine::kNumBodies> prims;
  for (size_t i = 0; i < tree.links.size(); ++i) {
    const urdf::Link& link = *tree.links[i];
    const int b = model_body[tree.body[i]];
    body_links[b].push_back(link.name);
    if (link.inertial) model.inertia[b] += LinkInertia(link, tree.X_BL[i], p_BO[b], source);
    AddPrimitives(link, tree.X_BL[i], p_BO[b], source, &prims[b]);
  }

  // Joints.
  for (int l = 0; l < kNumLegs; ++l) {
    for (int k = 0; k < kJointsPerLeg; ++k) {
      const int j = 3 * l + k;
      const MovingJoint& moving = tree.moving[legs[l][k]];
      const urdf::Joint& joint = *moving.joint;
      const std::string where = "joint " + Quoted(joint.name) + ": ";
      model.joint_names[j] = joint.name;
      const int parent = engine::ParentBody(1 + j);
      model.joint_offset[j] = p_BO[1 + j] - p_BO[parent];
      const Vec3 axis(joint.axis.x, joint.axis.y, joint.axis.z);
      if (!axis.allFinite() || !(axis.norm() > 0.0)) {
        Fail(source, where + "axis " + Vec(axis) + " is not a direction");
      }
      model.joint_axis[j] = (moving.X_BJ.R * axis.normalized()).normalized();
      if (!joint.limits) {
        Fail(source, where + "no <limit> (effort and velocity are needed)");
      }
      const urdf::JointLimits& limits = *joint.limits;
      if (joint.type == urdf::Joint::REVOLUTE) {
        if (!std::isfinite(limits.lower) || !std::isfinite(limits.upper) ||
            !(limits.lower < limits.upper)) {
          Fail(source, where + "limits lower " + Num(limits.lower) + ", upper " +
                           Num(limits.upper) + " (need finite lower < upper)");
        }
        model.q_lower[j] = limits.lower;
        model.q_upper[j] = limits.upper;
      } else {
        model.q_lower[j] = -std::numeric_limits<double>::infinity();
        model.q_upper[j] = std::numeric_limits<double>::infinity();
      }
      if (!std::isfinite(limits.effort) || !(limits.effort > 0.0)) {
        Fail(source, where + "effort limit " + Num(limits.effort) + " (must be > 0)");
      }
      if (!std::isfinite(limits.velocity) || !(limits.velocity > 0.0)) {
        Fail(source, where + "velocity limit " + Num(limits.velocity) + " (must be > 0)");
      }
      model.torque_limit[j] = limits.effort;
      model.velocity_limit[j] = limits.velocity;
      const double damping = joint.dynamics ? joint.dynamics->damping : 0.0;
      if (!std::isfinite(damping) || damping < 0.0) {
        Fail(source, where + "damping " + Num(damping) + " (must be finite and >= 0)");
      }
      model.damping[j] = damping;
    }
  }
  for (int b = 0; b < engine::kNumBodies; ++b) {
    const std::string what = b == 0 ? std::string("the base")
                                    : "the body moved by joint " + Quoted(model.joint_names[b - 1]);
    if (!(model.inertia[b].mass > 0.0)) {
      Fail(source, what + " (links " + NameList(body_links[b]) +
                       ") has no mass: none of its links has an <inertial> with a positive mass");
    }
    const Vec3 lambda =
        Eigen::SelfAdjointEigenSolver<Mat3>(model.inertia[b].InertiaAboutCom()).eigenvalues();
    if (!(lambda[0] > 0.0)) {
      Fail(source, what + " (links " + NameList(body_links[b]) +
                       ") has a rotational inertia that is not positive definite (smallest "
                       "eigenvalue " +
                       Num(lambda[0]) + ")");
    }
    // A mass distribution's principal moments satisfy the triangle inequality (I1 + I2 >= I3,
    // each is an integral of a sum of two squared coordinates). Checked on the lumped body: a
    // part's rounded-off inertia may break it (ANYmal C's hatch), the lumped one must not.
    if (lambda[0] + lambda[1] < (1.0 - 1e-6) * lambda[2]) {  // (inertias printed to ~6 digits)
      Fail(source, what + " (links " + NameList(body_links[b]) +
                       ") has principal moments of inertia " + Num(lambda[0]) + ", " +
                       Num(lambda[1]) + ", " + Num(lambda[2]) +
                       " that break the triangle inequality (no mass distribution has them)");
    }
  }

  // Standing pose: HFE +-0.4, KFE -+0.8 front/hind, signs following the axis' y component.
  for (int l = 0; l < kNumLegs; ++l) {
    const int j = 3 * l;
    const double front = l < 2 ? 1.0 : -1.0;
    const double s_hfe = model.joint_axis[j + 1].y() < 0.0 ? -1.0 : 1.0;
    const double s_kfe = model.joint_axis[j + 2].y() < 0.0 ? -1.0 : 1.0;
    model.q_stand.segment<3>(j) << 0.0, 0.4 * front * s_hfe, -0.8 * front * s_kfe;
    // Flexion (the knee springs' coordinate) is the knee bending the way the standing pose does.
    model.knee_flexion_sign[l] = -front * s_kfe;
  }
  model.q_stand = model.q_stand.cwiseMax(model.q_lower).cwiseMin(model.q_upper);

  // Feet: the sphere of each knee body farthest from the knee axis origin.
  for (int l = 0; l < kNumLegs; ++l) {
    const int b = 1 + 3 * l + 2;
    int foot = -1;
    for (int i = 0; i < static_cast<int>(prims[b].size()); ++i) {
      if (prims[b][i].kind != Primitive::Kind::kSphere) continue;
      if (foot < 0 || prims[b][i].X_OP.p.norm() > prims[b][foot].X_OP.p.norm()) foot = i;
    }
    if (foot < 0) {
      Fail(source, std::string("leg ") + kLegNames[l] + ": no <sphere> collision on the links " +
                       "after its knee joint " + Quoted(model.joint_names[b - 1]) + " (links " +
                       NameList(body_links[b]) + "); the foot must be a sphere");
    }
    model.foot_offset[l] = prims[b][foot].X_OP.p;
    const double radius = prims[b][foot].radius;
    if (l == 0) {
      model.foot_radius = radius;
    } else if (std::abs(radius - model.foot_radius) > 1e-12) {
      Fail(source, std::string("foot sphere radius ") + Num(radius) + " of leg " + kLegNames[l] +
                       " differs from leg LF's " + Num(model.foot_radius) +
                       " (the model has one foot radius)");
    }
    prims[b].erase(prims[b].begin() + foot);
  }

  // Collision shapes: the base box, then each leg's thigh and shank capsules.
  if (!prims[0].empty()) model.collision_shapes.push_back(BoundingBox(prims[0], 0));
  for (int l = 0; l < kNumLegs; ++l) {
    for (int k = 1; k < kJointsPerLeg; ++k) {
      const int b = 1 + 3 * l + k;
      if (prims[b].empty()) continue;
      const auto longest = std::max_element(prims[b].begin(), prims[b].end(),
                                            [](const Primitive& a, const Primitive& c) {
                                              return a.LargestDimension() < c.LargestDimension();
                                            });
      CollisionShape capsule = Capsule(*longest, b);
      if (k == 2 && !ClearOfFoot(model.foot_offset[l], model.foot_radius, &capsule)) continue;
      model.collision_shapes.push_back(capsule);
    }
  }

  // A quadruped fits in a box of a few metres: a joint or foot kilometres away is a typo (a
  // foot at -1e6 m imported as a robot standing 921 km tall, then failed in the first step).
  for (int j = 0; j < engine::kNumJoints; ++j) {
    if (!(model.joint_offset[j].norm() <= kMaxRobotExtent)) {
      Fail(source, "joint " + Quoted(model.joint_names[j]) + " is " +
                       Num(model.joint_offset[j].norm()) +
                       " m from its parent body's origin (more " + "than " + Num(kMaxRobotExtent) +
                       " m: not a legged robot)");
    }
  }
  for (int l = 0; l < kNumLegs; ++l) {
    if (!(model.foot_offset[l].norm() <= kMaxRobotExtent)) {
      Fail(source, std::string("the foot of leg ") + kLegNames[l] + " is " +
                       Num(model.foot_offset[l].norm()) + " m from its knee (more than " +
                       Num(kMaxRobotExtent) + " m: not a legged robot)");
    }
  }

  try {
    engine::Validate(model);
  } catch (const std::invalid_argument& e) {
    Fail(source, e.what());
  }
  return model;
}

engine::Model ImportUrdf(const std::string& path) {
  std::error_code error;
  if (std::filesystem::is_directory(path, error)) Fail(path, "cannot read: it is a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in) Fail(path, std::string("cannot open: ") + std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) Fail(path, "read error");
  return ImportUrdfString(text.str(), path);
}

}  // namespace springbok::robots
