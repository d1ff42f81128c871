#include "engine/model.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

namespace springbok::engine {
namespace {

std::string BodyName(const Model& model, int b) {
  return b == 0 ? std::string("base") : model.joint_names[b - 1] + " body";
}

}  // namespace

double Model::TotalMass() const {
  double m = 0.0;
  for (const Inertia& I : inertia) m += I.mass;
  return m;
}

ReachBounds ComputeReachBounds(const Model& model) {
  std::array<double, kNumBodies> body_reach{};  // from the body's own origin
  for (const CollisionShape& shape : model.collision_shapes) {
    double& r = body_reach[shape.body];
    r = std::max(r, shape.X_BS.p.norm() + ShapeExtent(shape));
  }
  for (int l = 0; l < kNumLegs; ++l) {
    double& r = body_reach[LegBody(l, kJointsPerLeg - 1)];
    r = std::max(r, model.foot_offset[l].norm() + model.foot_radius);
  }
  ReachBounds out;
  out.base = body_reach[0];
  for (int l = 0; l < kNumLegs; ++l) {
    // Joint k's origin is the origin of body k of the leg; body m >= k is at most the offsets of
    // joints k+1..m from it.
    for (int k = 0; k < kJointsPerLeg; ++k) {
      double chain = 0.0, reach = 0.0;
      for (int m = k; m < kJointsPerLeg; ++m) {
        if (m > k) chain += model.joint_offset[LegJoint(l, m)].norm();
        reach = std::max(reach, chain + body_reach[LegBody(l, m)]);
      }
      out.joint[LegJoint(l, k)] = reach;
    }
    out.base =
        std::max(out.base, model.joint_offset[LegJoint(l, 0)].norm() + out.joint[LegJoint(l, 0)]);
  }
  return out;
}

void Validate(const Model& model) {
  auto fail = [&](const std::string& what) {
    throw std::invalid_argument("model '" + model.name + "': " + what);
  };
  for (int b = 0; b < kNumBodies; ++b) {
    const Inertia& I = model.inertia[b];
    if (!std::isfinite(I.mass) || I.mass <= 0.0) {
      fail(BodyName(model, b) + " has mass " + std::to_string(I.mass) + " (must be > 0)");
    }
    if (!I.h.allFinite() || !I.I_o.allFinite())
      fail(BodyName(model, b) + " has a non-finite inertia");
    const double lambda_min =
        Eigen::SelfAdjointEigenSolver<Mat3>(I.InertiaAboutCom()).eigenvalues().minCoeff();
    if (lambda_min <= 0.0) {
      fail(BodyName(model, b) +
           " has a rotational inertia that is not positive definite (smallest "
           "eigenvalue " +
           std::to_string(lambda_min) + ")");
    }
  }
  for (int j = 0; j < kNumJoints; ++j) {
    const std::string& name = model.joint_names[j];
    if (!model.joint_offset[j].allFinite()) fail("joint " + name + " has a non-finite placement");
    if (std::abs(model.joint_axis[j].norm() - 1.0) > 1e-12) {
      fail("joint " + name + " axis is not a unit vector");
    }
    if (!(model.q_lower[j] < model.q_upper[j])) {
      fail("joint " + name + " has lower limit " + std::to_string(model.q_lower[j]) +
           " >= upper limit " + std::to_string(model.q_upper[j]));
    }
    if (!(model.torque_limit[j] > 0.0) || !(model.velocity_limit[j] > 0.0)) {
      fail("joint " + name + " needs positive torque and velocity limits");
    }
    if (!(model.damping[j] >= 0.0)) fail("joint " + name + " has negative damping");
    if (!(model.actuator.kp[j] >= 0.0) || !(model.actuator.kd[j] >= 0.0)) {
      fail("joint " + name + " has negative PD gains");
    }
  }
  for (int l = 0; l < kNumLegs; ++l) {
    if (std::abs(model.knee_flexion_sign[l]) != 1.0) {
      fail("knee_flexion_sign[" + std::to_string(l) +
           "] = " + std::to_string(model.knee_flexion_sign[l]) + " (must be +1 or -1)");
    }
  }
  if (!(model.foot_radius > 0.0)) fail("foot radius must be > 0");
  if (!(model.options.dt > 0.0) || !std::isfinite(model.options.dt)) {
    fail("options.dt = " + std::to_string(model.options.dt) + " (must be > 0)");
  }
  if (!model.options.gravity.allFinite()) fail("options.gravity is not finite");
}

VecQ NeutralConfiguration() {
  VecQ q = VecQ::Zero();
  q[3] = 1.0;  // quaternion w
  return q;
}

}  // namespace springbok::engine
