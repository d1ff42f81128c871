#include "tests/robots/dart_reference.h"

#include <dart/dynamics/BodyNode.hpp>
#include <dart/dynamics/FreeJoint.hpp>
#include <dart/dynamics/Skeleton.hpp>
#include <dart/utils/urdf/DartLoader.hpp>
#include <fstream>
#include <iostream>
#include <regex>
#include <sstream>
#include <stdexcept>

namespace springbok::testing {

const std::array<std::string, 12>& AnymalJointNames() {
  static const std::array<std::string, 12> names = {"LF_HAA", "LF_HFE", "LF_KFE", "RF_HAA",
                                                    "RF_HFE", "RF_KFE", "LH_HAA", "LH_HFE",
                                                    "LH_KFE", "RH_HAA", "RH_HFE", "RH_KFE"};
  return names;
}

struct DartReference::Impl {
  dart::dynamics::SkeletonPtr skel;
  std::array<int, 18> index;  // springbok coordinate -> DART coordinate
};

DartReference::DartReference(const std::string& urdf_path) : impl_(std::make_unique<Impl>()) {
  std::ifstream file(urdf_path);
  if (!file) throw std::runtime_error("cannot read " + urdf_path);
  std::stringstream buffer;
  buffer << file.rdbuf();
  // The visual meshes are not shipped with the description and carry no inertia: drop them.
  const std::string urdf =
      std::regex_replace(buffer.str(), std::regex("<visual>[\\s\\S]*?</visual>"), "");
  dart::utils::DartLoader loader;
  auto& skel = impl_->skel;
  skel = loader.parseSkeletonString(urdf, dart::common::Uri::createFromPath(urdf_path));
  if (skel == nullptr) throw std::runtime_error("DART could not parse " + urdf_path);
  if (skel->getRootJoint()->getType() != dart::dynamics::FreeJoint::getStaticType()) {
    throw std::runtime_error("DART root joint of " + urdf_path + " is not floating");
  }
  skel->setGravity(Eigen::Vector3d(0.0, 0.0, -9.81));

  // DART gives a link without <inertial> a default 1 kg; in URDF it is massless. DART warns on
  // zero mass (harmless for the quantities compared here), so its warnings are muted meanwhile.
  std::streambuf* cerr_buffer = std::cerr.rdbuf(nullptr);
  const std::regex link_block("<link name=\"([^\"]+)\"\\s*(/>|>([\\s\\S]*?)</link>)");
  for (auto it = std::sregex_iterator(urdf.begin(), urdf.end(), link_block);
       it != std::sregex_iterator(); ++it) {
    if ((*it)[3].str().find("<inertial>") != std::string::npos) continue;
    dart::dynamics::BodyNode* body = skel->getBodyNode((*it)[1].str());
    if (body != nullptr) {
      body->setInertia(
          dart::dynamics::Inertia(0.0, Eigen::Vector3d::Zero(), Eigen::Matrix3d::Zero()));
    }
  }
  std::cerr.rdbuf(cerr_buffer);

  // DART's free joint velocity is the base twist in the base frame, angular part first.
  for (int i = 0; i < 3; ++i) {
    impl_->index[i] = 3 + i;
    impl_->index[3 + i] = i;
  }
  for (int j = 0; j < 12; ++j) {
    const dart::dynamics::Joint* joint = skel->getJoint(AnymalJointNames()[j]);
    if (joint == nullptr) throw std::runtime_error("no joint " + AnymalJointNames()[j]);
    impl_->index[6 + j] = static_cast<int>(joint->getIndexInSkeleton(0));
  }
}

DartReference::~DartReference() = default;

int DartReference::NumDofs() const { return static_cast<int>(impl_->skel->getNumDofs()); }
double DartReference::TotalMass() const { return impl_->skel->getMass(); }

void DartReference::SetState(const std::array<double, 19>& q, const std::array<double, 18>& v) {
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();
  X_WB.linear() = Eigen::Quaterniond(q[3], q[4], q[5], q[6]).normalized().toRotationMatrix();
  X_WB.translation() = Eigen::Vector3d(q[0], q[1], q[2]);
  Eigen::VectorXd dq = Eigen::VectorXd::Zero(18);
  Eigen::VectorXd dv = Eigen::VectorXd::Zero(18);
  dq.head<6>() = dart::dynamics::FreeJoint::convertToPositions(X_WB);
  for (int i = 0; i < 18; ++i) dv[impl_->index[i]] = v[i];
  for (int j = 0; j < 12; ++j) dq[impl_->index[6 + j]] = q[7 + j];
  impl_->skel->setPositions(dq);
  impl_->skel->setVelocities(dv);
}

std::vector<double> DartReference::MassMatrix() const {
  const Eigen::MatrixXd M = impl_->skel->getMassMatrix();
  std::vector<double> out(18 * 18);
  for (int r = 0; r < 18; ++r) {
    for (int c = 0; c < 18; ++c) out[18 * r + c] = M(impl_->index[r], impl_->index[c]);
  }
  return out;
}

std::vector<double> DartReference::BiasForces() const {
  const Eigen::VectorXd b = impl_->skel->getCoriolisAndGravityForces();
  std::vector<double> out(18);
  for (int r = 0; r < 18; ++r) out[r] = b[impl_->index[r]];
  return out;
}

double DartReference::KineticEnergy() const { return impl_->skel->computeKineticEnergy(); }

std::array<double, 3> DartReference::PointPosition(const std::string& link,
                                                   const std::array<double, 3>& offset) const {
  const dart::dynamics::BodyNode* body = impl_->skel->getBodyNode(link);
  if (body == nullptr) throw std::runtime_error("no link " + link);
  const Eigen::Vector3d p =
      body->getWorldTransform() * Eigen::Vector3d(offset[0], offset[1], offset[2]);
  return {p.x(), p.y(), p.z()};
}

}  // namespace springbok::testing
