#include "learning/env/leg_ik.h"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace springbok::env {
namespace {

using engine::Vec3;

double Wrap(double a) {
  constexpr double kPi = std::numbers::pi;
  a = std::remainder(a, 2.0 * kPi);  // in [-pi, pi]
  return a <= -kPi ? a + 2.0 * kPi : a;
}

// Rotation about y by q applied to (x, z): (c x + s z, -s x + c z).
void RotY(double q, double x, double z, double* xo, double* zo) {
  const double c = std::cos(q), s = std::sin(q);
  *xo = c * x + s * z;
  *zo = -s * x + c * z;
}

}  // namespace

LegGeometry MakeLegGeometry(const engine::Model& model) {
  LegGeometry g;
  for (int l = 0; l < engine::kNumLegs; ++l) {
    const int j = 3 * l;
    // To 1e-9: a URDF gives its joint rotations to ~12 digits (ANYmal C's imported HFE and KFE
    // axes are 4.9e-12 off y); the IK's error from treating them as exact is of that order.
    constexpr double kAxisTolerance = 1e-9;
    const bool ok = (model.joint_axis[j] - Vec3::UnitX()).norm() < kAxisTolerance &&
                    (model.joint_axis[j + 1] - Vec3::UnitY()).norm() < kAxisTolerance &&
                    (model.joint_axis[j + 2] - Vec3::UnitY()).norm() < kAxisTolerance;
    if (!ok) {
      throw std::invalid_argument("MakeLegGeometry: leg " + std::to_string(l) + " of model '" +
                                  model.name +
                                  "' does not have joint axes x, y, y (HAA, HFE, KFE) to 1e-9");
    }
    g.p_B_haa[l] = model.joint_offset[j];
    g.p_hip_hfe[l] = model.joint_offset[j + 1];
    g.p_thigh_kfe[l] = model.joint_offset[j + 2];
    g.p_shank_foot[l] = model.foot_offset[l];
    g.knee_sign[l] = model.knee_flexion_sign[l];
  }
  return g;
}

Vec3 LegForwardKinematics(const LegGeometry& g, int l, const Vec3& q) {
  // Shank -> thigh -> hip -> base, each a rotation then the joint offset.
  const Vec3& f = g.p_shank_foot[l];
  Vec3 p;
  RotY(q[2], f.x(), f.z(), &p.x(), &p.z());
  p.y() = f.y();
  p += g.p_thigh_kfe[l];
  Vec3 t;
  RotY(q[1], p.x(), p.z(), &t.x(), &t.z());
  t.y() = p.y();
  t += g.p_hip_hfe[l];
  const double c = std::cos(q[0]), s = std::sin(q[0]);
  return g.p_B_haa[l] + Vec3(t.x(), c * t.y() - s * t.z(), s * t.y() + c * t.z());
}

bool LegInverseKinematics(const LegGeometry& g, int l, const Vec3& p_BF, Vec3* q) {
  bool reachable = true;
  const Vec3& o1 = g.p_hip_hfe[l];
  const Vec3& o2 = g.p_thigh_kfe[l];
  const Vec3& f = g.p_shank_foot[l];
  const Vec3 r = p_BF - g.p_B_haa[l];
  // HAA: the foot's lateral offset in the hip frame is the constant d.
  const double d = o1.y() + o2.y() + f.y();
  double radicand = r.y() * r.y() + r.z() * r.z() - d * d;
  if (radicand < 0.0) {
    reachable = false;
    radicand = 0.0;
  }
  const double z_h = -std::sqrt(radicand);
  (*q)[0] = Wrap(std::atan2(r.z(), r.y()) - std::atan2(z_h, d));
  // KFE: law of cosines in the sagittal plane of the HFE frame.
  const double sx = r.x() - o1.x(), sz = z_h - o1.z();
  const double kx = o2.x(), kz = o2.z(), gx = f.x(), gz = f.z();
  const double k_norm = std::hypot(kx, kz), g_norm = std::hypot(gx, gz);
  double cos_alpha =
      (sx * sx + sz * sz - k_norm * k_norm - g_norm * g_norm) / (2.0 * k_norm * g_norm);
  if (cos_alpha > 1.0 || cos_alpha < -1.0) {
    reachable = false;
    cos_alpha = std::clamp(cos_alpha, -1.0, 1.0);
  }
  const double alpha = g.knee_sign[l] * std::acos(cos_alpha);
  (*q)[2] = Wrap(alpha + std::atan2(gz, gx) - std::atan2(kz, kx));
  // HFE: the angle that turns w = k + R(q_KFE) g onto s.
  double wx, wz;
  RotY((*q)[2], gx, gz, &wx, &wz);
  wx += kx;
  wz += kz;
  (*q)[1] = Wrap(std::atan2(wz, wx) - std::atan2(sz, sx));
  return reachable;
}

}  // namespace springbok::env
