#include "robots/standing.h"

#include <algorithm>
#include <limits>

#include "engine/kinematics.h"
#include "engine/rnea.h"

namespace springbok::robots {

void PlaceStanding(const engine::Model& model, const terrains::Heightfield& terrain, double x,
                   double y, engine::Data* data, double clearance) {
  data->q = engine::NeutralConfiguration();
  data->q[0] = x;
  data->q[1] = y;
  data->q.tail<engine::kNumJoints>() = model.q_stand;
  data->v.setZero();
  data->q_target = model.q_stand;
  data->solver.num_previous = 0;
  engine::ForwardKinematics(model, data);
  double z = -std::numeric_limits<double>::infinity();
  for (const engine::Vec3& p : data->p_WF) {
    z = std::max(z, terrain.Height(p.x(), p.y()) + model.foot_radius - p.z());
  }
  data->q[2] = z + clearance;
  engine::ForwardKinematics(model, data);
}

double StandingBaseHeight(const engine::Model& model) {
  engine::Data d(model);
  d.q = engine::NeutralConfiguration();
  d.q.tail<engine::kNumJoints>() = model.q_stand;
  engine::ForwardKinematics(model, &d);
  double lowest = std::numeric_limits<double>::infinity();
  for (const engine::Vec3& p : d.p_WF) lowest = std::min(lowest, p.z());
  return model.foot_radius - lowest;
}

engine::VecJ StaticStandingTorque(const engine::Model& model, const engine::VecJ& q_joints) {
  engine::Data d(model);
  d.q = engine::NeutralConfiguration();
  d.q.tail<engine::kNumJoints>() = q_joints;
  d.v.setZero();
  engine::ForwardKinematics(model, &d);
  engine::FootJacobians(model, &d);
  engine::BiasForces(model, &d);  // v = 0: the gravity torques
  const engine::Vec3 f(0.0, 0.0, -model.TotalMass() * model.options.gravity.z() / 4.0);
  engine::VecJ tau = d.bias.tail<engine::kNumJoints>();
  for (int l = 0; l < engine::kNumLegs; ++l) {
    tau.segment<3>(3 * l) -= d.J_foot_leg[l].transpose() * f;
  }
  return tau;
}

}  // namespace springbok::robots
