// Spatial algebra for the articulated-body algorithms: motions, forces, rigid inertias and rigid
// transforms, as plain value types over fixed-size Eigen vectors.
//
// Conventions (used everywhere in springbok; this is the one place they are written down):
//
//   Frames. W is the world frame (z up). B is the base body frame (x forward, y left, z up).
//   Every body of the tree has a frame whose origin is on its joint axis. Monogram notation:
//     X_AB   pose of frame B in frame A (rotation R_AB, translation p_AB = position of B's origin
//            in A); X_AC = X_AB * X_BC.
//     p_AF   position of point F, measured from A's origin, expressed in A.
//     v_AB_C spatial velocity of frame B relative to A, expressed in C (when C = B we write v_B).
//
//   Spatial vectors store the LINEAR part first, then the angular part (as Pinocchio does):
//     Motion m = (v, w): v is the velocity of the point at the expressing frame's origin, w the
//                        angular velocity.
//     Force  f = (f, n): f is the force, n the moment about the expressing frame's origin.
//   A body's velocity is always expressed in its own frame ("body twist"). Its time derivative in
//   those coordinates is the spatial acceleration used by RNEA, CRBA and ABA (Featherstone,
//   "Rigid Body Dynamics Algorithms", 2008, ch. 2).
//
//   Generalised coordinates (engine/model.h): q = [p_WB (3), quaternion of R_WB as (w, x, y, z)
//   (4), 12 joint angles]; v = [linear velocity of B's origin in B (3), angular velocity of B in
//   B (3), 12 joint rates]. So the base part of v is exactly the Motion v_B.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace springbok::engine {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

/// Skew-symmetric matrix [a]x such that [a]x b = a x b.
inline Mat3 Skew(const Vec3& a) {
  Mat3 s;
  s << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return s;
}

/// A spatial motion vector (twist or spatial acceleration): linear part, then angular part.
struct Motion {
  Vec3 lin = Vec3::Zero();  // velocity of the point at the frame origin (m/s, or m/s^2)
  Vec3 ang = Vec3::Zero();  // angular velocity (rad/s, or rad/s^2)

  static Motion Zero() { return {}; }
  Vec6 ToVector() const {
    Vec6 out;
    out << lin, ang;
    return out;
  }
  static Motion FromVector(const Vec6& m) { return {m.head<3>(), m.tail<3>()}; }

  Motion operator+(const Motion& o) const { return {lin + o.lin, ang + o.ang}; }
  Motion operator-(const Motion& o) const { return {lin - o.lin, ang - o.ang}; }
  Motion operator*(double s) const { return {lin * s, ang * s}; }
  Motion& operator+=(const Motion& o) {
    lin += o.lin;
    ang += o.ang;
    return *this;
  }
};

/// A spatial force vector (wrench or momentum): linear part, then the moment about the origin.
struct Force {
  Vec3 lin = Vec3::Zero();  // force (N) or linear momentum
  Vec3 ang = Vec3::Zero();  // moment about the frame origin (N m) or angular momentum

  static Force Zero() { return {}; }
  Vec6 ToVector() const {
    Vec6 out;
    out << lin, ang;
    return out;
  }
  static Force FromVector(const Vec6& f) { return {f.head<3>(), f.tail<3>()}; }

  Force operator+(const Force& o) const { return {lin + o.lin, ang + o.ang}; }
  Force operator-(const Force& o) const { return {lin - o.lin, ang - o.ang}; }
  Force& operator+=(const Force& o) {
    lin += o.lin;
    ang += o.ang;
    return *this;
  }
  Force& operator-=(const Force& o) {
    lin -= o.lin;
    ang -= o.ang;
    return *this;
  }
  /// Power <f, m> = f . v + n . w.
  double Dot(const Motion& m) const { return lin.dot(m.lin) + ang.dot(m.ang); }
};

/// Motion cross motion, m1 x m2 (Featherstone eq. 2.31): the derivative of m2 in a frame moving
/// with m1.
inline Motion Cross(const Motion& m1, const Motion& m2) {
  return {m1.ang.cross(m2.lin) + m1.lin.cross(m2.ang), m1.ang.cross(m2.ang)};
}

/// Motion cross force, m x* f (Featherstone eq. 2.32).
inline Force CrossStar(const Motion& m, const Force& f) {
  return {m.ang.cross(f.lin), m.ang.cross(f.ang) + m.lin.cross(f.lin)};
}

/// Rigid transform X_AB: the pose of frame B in frame A.
struct Transform {
  Mat3 R = Mat3::Identity();  // R_AB: rotates B-coordinates into A-coordinates
  Vec3 p = Vec3::Zero();      // p_AB: B's origin, measured from A's origin, in A

  static Transform Identity() { return {}; }

  /// X_AC = X_AB * X_BC.
  Transform operator*(const Transform& X_BC) const { return {R * X_BC.R, p + R * X_BC.p}; }
  Transform Inverse() const { return {R.transpose(), -(R.transpose() * p)}; }
  /// Point in B to point in A: p_AF = R_AB p_BF + p_AB.
  Vec3 ActPoint(const Vec3& p_BF) const { return R * p_BF + p; }

  /// Motion expressed in B -> the same motion expressed in A.
  Motion Act(const Motion& m) const {
    const Vec3 ang = R * m.ang;
    return {R * m.lin + p.cross(ang), ang};
  }
  /// Motion expressed in A -> the same motion expressed in B.
  Motion ActInv(const Motion& m) const {
    return {R.transpose() * (m.lin - p.cross(m.ang)), R.transpose() * m.ang};
  }
  /// Force expressed in B -> the same force expressed in A.
  Force Act(const Force& f) const {
    const Vec3 lin = R * f.lin;
    return {lin, R * f.ang + p.cross(lin)};
  }
  /// Force expressed in A -> the same force expressed in B.
  Force ActInv(const Force& f) const {
    return {R.transpose() * f.lin, R.transpose() * (f.ang - p.cross(f.lin))};
  }
  /// 6x6 matrix of Act on motions (rows/columns: linear, angular).
  Mat6 MotionMatrix() const {
    Mat6 X;
    X << R, Skew(p) * R, Mat3::Zero(), R;
    return X;
  }
};

/// Spatial inertia of a rigid body about the origin of the frame it is expressed in, stored as
/// mass m, first moment h = m c (c: centre of mass) and rotational inertia I_o about the origin
/// (Featherstone eq. 2.63). Composite inertias are plain sums in this form.
struct Inertia {
  double mass = 0.0;        // kg
  Vec3 h = Vec3::Zero();    // m * c (kg m)
  Mat3 I_o = Mat3::Zero();  // rotational inertia about the frame origin (kg m^2)

  static Inertia Zero() { return {}; }
  /// From mass, centre of mass c and rotational inertia I_c about the centre of mass, all in the
  /// expressing frame (parallel-axis theorem: I_o = I_c - m [c]x [c]x).
  static Inertia FromMassComInertia(double m, const Vec3& c, const Mat3& I_c) {
    const Mat3 cx = Skew(c);
    return {m, m * c, I_c - m * cx * cx};
  }
  Vec3 Com() const { return h / mass; }
  /// Rotational inertia about the centre of mass.
  Mat3 InertiaAboutCom() const {
    const Mat3 hx = Skew(h);
    return I_o + hx * hx / mass;
  }

  Inertia operator+(const Inertia& o) const { return {mass + o.mass, h + o.h, I_o + o.I_o}; }
  Inertia& operator+=(const Inertia& o) {
    mass += o.mass;
    h += o.h;
    I_o += o.I_o;
    return *this;
  }

  /// Momentum I m: f = m v - h x w, n = I_o w + h x v.
  Force operator*(const Motion& m) const {
    return {mass * m.lin - h.cross(m.ang), I_o * m.ang + h.cross(m.lin)};
  }
  /// Kinetic energy 1/2 m^T I m.
  double KineticEnergy(const Motion& m) const { return 0.5 * ((*this) * m).Dot(m); }

  /// 6x6 matrix (rows/columns: linear, angular).
  Mat6 Matrix() const {
    Mat6 I;
    const Mat3 hx = Skew(h);
    I << mass * Mat3::Identity(), -hx, hx, I_o;
    return I;
  }
};

/// The inertia expressed in B (about B's origin) -> the same inertia expressed in A (about A's
/// origin), given X_AB.
inline Inertia Act(const Transform& X_AB, const Inertia& I_B) {
  // With h_r = R h: I_o' = R I_o R^T - ([h_r]x[p]x + [p]x[h_r]x + m [p]x[p]x) (parallel-axis
  // theorem on the rotated inertia, no division by the mass), expanded with
  // [a]x[b]x = b a^T - (a.b) 1 so that no 3x3 product is formed besides the rotation.
  const Vec3 h_rot = X_AB.R * I_B.h;
  const Vec3& p = X_AB.p;
  Inertia out;
  out.mass = I_B.mass;
  out.h = h_rot + I_B.mass * p;
  out.I_o.noalias() = X_AB.R * I_B.I_o * X_AB.R.transpose();
  out.I_o.noalias() -= p * (h_rot + I_B.mass * p).transpose() + h_rot * p.transpose();
  out.I_o.diagonal().array() += 2.0 * h_rot.dot(p) + I_B.mass * p.squaredNorm();
  return out;
}

/// Rotation by angle `angle` (rad) about the unit axis `axis` (Rodrigues' formula,
/// R = c 1 + s [a]x + (1 - c) a a^T).
inline Mat3 AxisAngle(const Vec3& axis, double angle) {
  const double s = std::sin(angle);
  const double c = std::cos(angle);
  Mat3 R = (1.0 - c) * axis * axis.transpose() + s * Skew(axis);
  R.diagonal().array() += c;
  return R;
}

}  // namespace springbok::engine
