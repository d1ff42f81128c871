#include "robots/mjcf_export.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <charconv>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "terrains/atomic_file.h"

namespace springbok::robots {
namespace {

using engine::Mat3;
using engine::Vec3;

// The shortest decimal that reads back as exactly `value`.
std::string Num(double value) {
  char buf[32];
  const auto result = std::to_chars(buf, buf + sizeof(buf), value);
  return std::string(buf, result.ptr);
}

std::string Vec(const Vec3& v) { return Num(v.x()) + " " + Num(v.y()) + " " + Num(v.z()); }

// MuJoCo quaternion (w x y z) of a rotation matrix.
std::string Quat(const Mat3& R) {
  const Eigen::Quaterniond q(R);
  return Num(q.w()) + " " + Num(q.x()) + " " + Num(q.y()) + " " + Num(q.z());
}

bool IsFlat(const terrains::Heightfield& terrain) {
  return terrain.max_height() == terrain.min_height();
}

std::string BodyName(const engine::Model& model, int b) {
  return b == 0 ? "base" : model.joint_names[b - 1] + "_link";
}

// <inertial> at the centre of mass, in principal axes (our eigendecomposition, to full double
// precision: MuJoCo's own diagonalisation of a fullinertia is iterative and leaves ~1e-8).
std::string Inertial(const engine::Inertia& I) {
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(I.InertiaAboutCom());
  Mat3 R = eig.eigenvectors();
  if (R.determinant() < 0.0) R.col(2) = -R.col(2);  // a rotation, not a reflection
  return "<inertial pos=\"" + Vec(I.Com()) + "\" quat=\"" + Quat(R) + "\" mass=\"" + Num(I.mass) +
         "\" diaginertia=\"" + Vec(eig.eigenvalues()) + "\"/>";
}

// The collision geoms of body b: its shapes and, on a shank, the foot sphere.
std::string Geoms(const engine::Model& model, int b, const std::string& indent) {
  std::string out;
  int n = 0;
  for (const engine::CollisionShape& s : model.collision_shapes) {
    if (s.body != b) continue;
    const std::string name = BodyName(model, b) + "_shape" + std::to_string(n++);
    const std::string pose = "pos=\"" + Vec(s.X_BS.p) + "\" quat=\"" + Quat(s.X_BS.R) + "\"";
    if (s.type == engine::CollisionShape::Type::kCapsule) {
      out += indent + "<geom name=\"" + name + "\" type=\"capsule\" size=\"" + Num(s.radius) + " " +
             Num(s.half_length) + "\" " + pose + "/>\n";
    } else {
      out += indent + "<geom name=\"" + name + "\" type=\"box\" size=\"" + Vec(s.half_extents) +
             "\" " + pose + "/>\n";
    }
  }
  if (b >= 1 && (b - 1) % engine::kJointsPerLeg == 2) {
    const int leg = engine::LegOfJoint(b - 1);
    out += indent + "<geom name=\"" + model.joint_names[b - 1].substr(0, 2) +
           "_foot\" type=\"sphere\" size=\"" + Num(model.foot_radius) + "\" pos=\"" +
           Vec(model.foot_offset[leg]) + "\"/>\n";
  }
  return out;
}

}  // namespace

std::string MjcfString(const engine::Model& model, const terrains::Heightfield* terrain,
                       const std::string& hfield_file) {
  const engine::Options& o = model.options;
  std::string x;
  x += "<!-- " + model.name + ", written by springbok (robots/mjcf_export.h) -->\n";
  x += "<mujoco model=\"" + model.name + "\">\n";
  x += "  <compiler angle=\"radian\" inertiafromgeom=\"false\"/>\n";
  x += "  <option timestep=\"" + Num(o.dt) + "\" gravity=\"" + Vec(o.gravity) +
       "\" cone=\"elliptic\"/>\n";
  // Robot geoms (contype 1, conaffinity 0) touch the ground (contype 0, conaffinity 1) only.
  x += "  <default>\n    <geom contype=\"1\" conaffinity=\"0\" condim=\"3\" friction=\"" +
       Num(o.friction) + " 0.005 0.0001\"/>\n  </default>\n";

  const bool hfield = terrain != nullptr && !IsFlat(*terrain);
  if (hfield) {
    const double rx = 0.5 * (terrain->nx() - 1) * terrain->cell_size();
    const double ry = 0.5 * (terrain->ny() - 1) * terrain->cell_size();
    const double elevation = terrain->max_height() - terrain->min_height();
    x += "  <asset>\n    <hfield name=\"terrain\" file=\"" + hfield_file + "\" size=\"" + Num(rx) +
         " " + Num(ry) + " " + Num(elevation) + " 1\"/>\n  </asset>\n";
  }
  x += "  <worldbody>\n";
  if (terrain != nullptr) {
    const std::string ground = "contype=\"0\" conaffinity=\"1\"";
    if (hfield) {
      const Eigen::Vector2d c = 0.5 * (terrain->origin() + terrain->far_corner());
      x += "    <geom name=\"terrain\" type=\"hfield\" hfield=\"terrain\" pos=\"" + Num(c.x()) +
           " " + Num(c.y()) + " " + Num(terrain->min_height()) + "\" " + ground + "/>\n";
    } else {
      x += "    <geom name=\"terrain\" type=\"plane\" size=\"0 0 1\" pos=\"0 0 " +
           Num(terrain->min_height()) + "\" " + ground + "/>\n";
    }
  }
  x += "    <body name=\"base\" pos=\"0 0 0\">\n      <freejoint name=\"base\"/>\n";
  x += "      " + Inertial(model.inertia[0]) + "\n" + Geoms(model, 0, "      ");
  for (int l = 0; l < engine::kNumLegs; ++l) {
    std::string indent = "      ";
    for (int k = 0; k < engine::kJointsPerLeg; ++k) {
      const int j = engine::kJointsPerLeg * l + k;
      const int b = 1 + j;
      x += indent + "<body name=\"" + BodyName(model, b) + "\" pos=\"" +
           Vec(model.joint_offset[j]) + "\">\n";
      indent += "  ";
      x += indent + "<joint name=\"" + model.joint_names[j] + "\" type=\"hinge\" axis=\"" +
           Vec(model.joint_axis[j]) + "\" limited=\"true\" range=\"" + Num(model.q_lower[j]) + " " +
           Num(model.q_upper[j]) + "\" damping=\"" + Num(model.damping[j]) + "\"/>\n";
      x += indent + Inertial(model.inertia[b]) + "\n" + Geoms(model, b, indent);
    }
    for (int k = engine::kJointsPerLeg - 1; k >= 0; --k) {
      indent.resize(indent.size() - 2);
      x += indent + "</body>\n";
    }
  }
  x += "    </body>\n  </worldbody>\n  <actuator>\n";
  for (int j = 0; j < engine::kNumJoints; ++j) {
    const double kp = model.actuator.kp[j], kd = model.actuator.kd[j];
    x += "    <general name=\"" + model.joint_names[j] + "\" joint=\"" + model.joint_names[j] +
         "\" gainprm=\"" + Num(kp) + "\" biastype=\"affine\" biasprm=\"0 " + Num(-kp) + " " +
         Num(-kd) + "\" forcelimited=\"true\" forcerange=\"" + Num(-model.torque_limit[j]) + " " +
         Num(model.torque_limit[j]) + "\"/>\n";
  }
  x += "  </actuator>\n</mujoco>\n";
  return x;
}

void WriteMjcf(const engine::Model& model, const terrains::Heightfield* terrain,
               const std::string& xml_path) {
  const std::filesystem::path xml(xml_path);
  std::filesystem::path bin = xml;
  bin.replace_extension(".hfield.bin");
  const bool hfield = terrain != nullptr && !IsFlat(*terrain);
  if (hfield) {
    std::ofstream out = terrains::OpenAtomic(bin.string());
    const std::int32_t nrow = terrain->ny(), ncol = terrain->nx();
    out.write(reinterpret_cast<const char*>(&nrow), sizeof(nrow));
    out.write(reinterpret_cast<const char*>(&ncol), sizeof(ncol));
    std::vector<float> data(static_cast<std::size_t>(nrow) * ncol);
    for (int r = 0; r < nrow; ++r) {
      for (int c = 0; c < ncol; ++c) data[r * ncol + c] = terrain->VertexHeight(c, r);
    }
    out.write(reinterpret_cast<const char*>(data.data()),
              static_cast<std::streamsize>(data.size() * sizeof(float)));
    terrains::CommitAtomic(&out, bin.string());
  }
  std::ofstream out = terrains::OpenAtomic(xml_path);
  out << MjcfString(model, terrain, bin.filename().string());
  terrains::CommitAtomic(&out, xml_path);
}

}  // namespace springbok::robots
