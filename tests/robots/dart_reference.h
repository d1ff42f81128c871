// The reference URDF loaded by DART, an independent rigid-body library, behind an interface of
// plain arrays. DART is built without -march=native, so its Eigen types have a different
// alignment than ours: no Eigen type may cross this interface, and dart_reference.cc is compiled
// for the generic architecture.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

namespace springbok::testing {

class DartReference {
 public:
  /// Loads `urdf_path` with a floating root joint and gravity (0, 0, -9.81). Throws on failure.
  explicit DartReference(const std::string& urdf_path);
  ~DartReference();

  int NumDofs() const;
  double TotalMass() const;

  /// Sets the state in springbok's coordinates: q = [p_WB, quat (w, x, y, z), joints] (19) and
  /// v = [v_B, w_B, joint rates] (18), joints in the order of `joint_names`.
  void SetState(const std::array<double, 19>& q, const std::array<double, 18>& v);

  /// Mass matrix (18 x 18, row-major) and bias forces C v + g (18) in springbok's coordinates.
  std::vector<double> MassMatrix() const;
  std::vector<double> BiasForces() const;
  double KineticEnergy() const;

  /// World position of the point `offset` (in the link's frame) of link `link`.
  std::array<double, 3> PointPosition(const std::string& link,
                                      const std::array<double, 3>& offset) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The joint order springbok uses for ANYmal C, by URDF joint name.
const std::array<std::string, 12>& AnymalJointNames();

}  // namespace springbok::testing
