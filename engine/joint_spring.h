// A tension spring acting on one joint through a tabulated wire path: the engine's side of the
// parallel-elastic knee. robots/cam_knee.h fills the table from the exact cam geometry when a
// design is set (once per episode); the step only evaluates it (DESIGN.md section 3).
#pragma once

#include <algorithm>
#include <array>

namespace springbok::engine {

/// Spring torque tau(q) = -k max(dl(q), 0) d(dl)/dq about a joint, with the elongation dl(q)
/// (m) of the spring tabulated over the joint's flexion q (rad) in [q_min, q_max]: quintic Hermite
/// polynomials on a uniform grid of kNumSegments segments that match dl, d(dl)/dq and
/// d^2(dl)/dq^2 at the nodes. The torque is exactly -dE/dq of the table's own energy
/// E = k/2 max(dl, 0)^2, and its only kink is where the spring goes slack (dl = 0). Outside
/// [q_min, q_max], dl continues linearly with the end slope. A default-constructed table (k = 0)
/// is the rigid baseline: zero torque everywhere. Fixed size (4.6 kB), no allocation, O(1).
class JointSpringTable {
 public:
  static constexpr int kNumSegments = 96;
  static constexpr int kNumNodes = kNumSegments + 1;
  /// Node values: for each node i (q_i = q_min + i h), dl, d(dl)/dq and d^2(dl)/dq^2.
  struct Node {
    double dl = 0.0;       // m
    double dl_dq = 0.0;    // m / rad
    double d2l_dq2 = 0.0;  // m / rad^2
  };

  /// The rigid baseline.
  JointSpringTable() = default;

  /// Builds the table of a spring of stiffness k (N/m, >= 0) from kNumNodes node values on the
  /// uniform grid over [q_min, q_max] (rad, q_max > q_min). The caller validates the numbers.
  void Set(double stiffness, double q_min, double q_max, const std::array<Node, kNumNodes>& nodes);

  /// False for the rigid baseline (k = 0): the step skips the spring.
  bool active() const { return stiffness_ > 0.0; }

  /// tau(q) (N m) at flexion q (rad).
  double Torque(double q) const {
    double dl, dl_dq;
    Evaluate(q, &dl, &dl_dq, nullptr);
    return -stiffness_ * std::max(dl, 0.0) * dl_dq;  // std::max keeps a NaN
  }

  /// tau(q) (N m) and its derivative d(tau)/dq (N m / rad) at flexion q (rad), for the implicit
  /// integration of the spring's stiffness.
  void TorqueAndRate(double q, double* tau, double* dtau_dq) const {
    double dl, dl_dq, d2l_dq2;
    Evaluate(q, &dl, &dl_dq, &d2l_dq2);
    const double stretch = std::max(dl, 0.0);
    *tau = -stiffness_ * stretch * dl_dq;
    *dtau_dq = dl > 0.0 ? -stiffness_ * (dl_dq * dl_dq + stretch * d2l_dq2) : 0.0;
  }

  /// dl, d(dl)/dq and d^2(dl)/dq^2 of the interpolant at q (the last is 0 outside the range).
  void Interpolate(double q, double* dl, double* dl_dq, double* d2l_dq2) const {
    Evaluate(q, dl, dl_dq, d2l_dq2);
  }

  double stiffness() const { return stiffness_; }

 private:
  // The interpolant at q: dl, d(dl)/dq and, if d2l_dq2 is not null, d^2(dl)/dq^2. Segment i and
  // local coordinate t in [0, 1] of q clamped to [q_min, q_max] (q_in); beyond the range dl
  // continues linearly (zero second derivative). A NaN q maps to q_min and gives a NaN dl.
  void Evaluate(double q, double* dl, double* dl_dq, double* d2l_dq2) const {
    const double q_in = !(q > q_min_) ? q_min_ : (q < q_max_ ? q : q_max_);
    const double s = (q_in - q_min_) * inv_h_;
    const int i = static_cast<int>(s) < kNumSegments ? static_cast<int>(s) : kNumSegments - 1;
    const double t = s - i;
    const std::array<double, 6>& c = coeffs_[i];
    // Estrin's scheme: shorter dependency chains than Horner's.
    const double t2 = t * t;
    const double y = (c[0] + c[1] * t) + t2 * ((c[2] + c[3] * t) + t2 * (c[4] + c[5] * t));
    const double dy =
        (c[1] + 2.0 * c[2] * t) + t2 * ((3.0 * c[3] + 4.0 * c[4] * t) + t2 * (5.0 * c[5]));
    *dl_dq = dy * inv_h_;
    *dl = y + *dl_dq * (q - q_in);
    if (d2l_dq2 != nullptr) {
      const double d2y = (2.0 * c[2] + 6.0 * c[3] * t) + t2 * (12.0 * c[4] + 20.0 * c[5] * t);
      *d2l_dq2 = q == q_in ? d2y * inv_h_ * inv_h_ : 0.0;
    }
  }

  double stiffness_ = 0.0;  // k (N/m)
  double q_min_ = 0.0;      // first node (rad)
  double q_max_ = 1.0;      // last node (rad)
  double inv_h_ = 0.0;      // 1 / node spacing (1/rad)
  // Per segment, dl(t) = sum_j coeffs_[i][j] t^j with t in [0, 1] across the segment (m).
  std::array<std::array<double, 6>, kNumSegments> coeffs_{};
};

}  // namespace springbok::engine
