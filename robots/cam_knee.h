// The parallel-elastic cam knee (PEA) of Bjelonic et al., RA-L 2023, Sec. II-A: a tension spring on
// the thigh pulls a wire that wraps around an elliptic cam fixed to the shank.
//
// Geometry (ours; the paper leaves it open). All points lie in the leg's sagittal plane.
//   Knee frame K: fixed to the thigh, origin on the knee axis; x_K along the shank of the straight
//   leg (knee -> foot at q = 0); z_K the knee axis, oriented so that flexion is a positive
//   rotation; y_K = z_K x x_K. The thigh runs from the knee to the hip along -x_K (0.285 m on
//   ANYmal C). Flexion q >= 0 (rad) rotates the shank, and the cam with it, by q about z_K. Cam: an
//   ellipse centred on the knee axis with semi-axes a, b, rotated by phi = phi0 + q, so p_KC(theta)
//   = R(phi) [a cos(theta), b sin(theta)]^T (paper eq. 4); theta is the parametric angle of a cam
//   point, phi0 the angle of the a-axis to the shank axis. Spring: stiffness k_s, anchored on the
//   thigh at A, p_KA = (-0.20, 0) m by default (on the thigh axis, 0.20 m from the knee, 0.085 m
//   short of the hip). Wire: from A straight to the tangent point C on the cam (paper eq. 2),
//   wrapped along the cam to an attachment point fixed on the cam. Of the two tangent points, C is
//   the one where the wire's moment on the shank opposes flexion, (p_KC x p_KA)_z < 0 (C on the
//   -y_K side when A is on the thigh axis), so that flexing winds wire onto the cam. This is the
//   paper's side rule (eq. 3) written as a moment sign, which stays unambiguous for a circle. The
//   attachment point is assumed far enough along the cam that the wire stays wrapped over the whole
//   range; its position only shifts the constant L0. Elongation dl(q) = |A - C(q)| + wrapped arc(q)
//   - L0, with L0 set by dl(qbar) = 0. The wire only pulls: it is slack for dl < 0. Torque about
//   z_K (positive flexes): tau_s(q) = -k_s max(dl, 0) d(dl)/dq, where d(dl)/dq is the wire's lever
//   arm about the knee axis (paper eq. 1, tau_s = F_s x l_r).
//
// Each leg's signed KFE angle maps to flexion with KneeFlexion(); its KFE torque is then
// flexion_sign * tau_s.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <string_view>

#include "engine/data.h"
#include "engine/joint_spring.h"

namespace springbok::robots {

/// Mounting, spring and design-space numbers shared by all designs (not optimised).
struct CamKneeParams {
  double spring_stiffness = 4154.0;  ///< k_s (N/m), the paper's spring (Sec. IV).
  Eigen::Vector2d p_KA{-0.20, 0.0};  ///< spring anchor A on the thigh, in K (m).
  double q_min = 0.0;                ///< lower end of the tabulated flexion range (rad).
  double q_max = 2.8;                ///< upper end of the tabulated flexion range (rad).
  // Constraints c(d) >= 0. All numbers below are our assumptions, not the paper's, sized so that
  // the paper's designs are feasible: its build (PaperCamDesign()) and its first-principles
  // circle (r = 9.02 cm, q_bar = 0; ours for ANYmal C is FirstPrinciplesCamDesign()). The spring's
  // rating applies over the knee's working range (ANYmal's gaits flex the knee to ~1.3 rad on
  // average, paper Sec. IV-B); the table still covers [q_min, q_max] for falls and crouches.
  double max_cam_along_shank = 0.095;   ///< cam half-extent along the shank axis (m).
  double max_cam_across_shank = 0.095;  ///< cam half-extent across the shank axis (m).
  double min_aspect_ratio = 0.25;       ///< min(a, b) / max(a, b), or a = b = 0 (1).
  double min_free_wire = 0.05;          ///< |A| - max(a, b): free wire before the cam (m).
  double q_rated_max = 2.2;             ///< the knee's working range ends here (rad).
  double max_spring_travel = 0.20;      ///< spring elongation over [q_min, q_rated_max] (m).
  double max_spring_force = 1000.0;     ///< rated spring force over [q_min, q_rated_max] (N).
};

/// Design vector d = [qbar, a, b, phi0] (paper Sec. II-A). All zero is the rigid baseline.
struct CamDesign {
  double q_bar = 0.0;  ///< flexion at which the spring is relaxed, dl(qbar) = 0 (rad).
  double a = 0.0;      ///< cam semi-axis along the cam's x axis (m).
  double b = 0.0;      ///< cam semi-axis along the cam's y axis (m).
  double phi0 = 0.0;   ///< angle of the cam's x axis to the shank axis at q = 0 (rad).

  /// d = [qbar (rad), a (m), b (m), phi0 (rad)].
  Eigen::Vector4d ToVector() const { return {q_bar, a, b, phi0}; }
  /// Inverse of ToVector().
  static CamDesign FromVector(const Eigen::Vector4d& d) { return {d[0], d[1], d[2], d[3]}; }
};

/// The design the paper built and tested (Sec. IV): a = 8.1 cm, b = 6.0 cm, phi0 = 0, qbar = 0.36.
CamDesign PaperCamDesign();

/// Knee flexion (rad) of a leg from its signed KFE angle q_kfe (rad): flexion_sign * q_kfe, with
/// flexion_sign = +1 or -1 per leg (on ANYmal C, -1 for the front legs whose KFE stands at -0.8).
constexpr double KneeFlexion(double q_kfe, double flexion_sign) { return flexion_sign * q_kfe; }

/// Arc length (m) of the ellipse c(t) = (a cos t, b sin t) from t = 0 to t = theta (any real,
/// rad): S(theta) = int_0^theta sqrt(a^2 sin^2 t + b^2 cos^2 t) dt, an incomplete elliptic integral
/// of the second kind. Exact for a = b (S = a theta), including a = b = 0. a, b >= 0 (m).
double EllipseArcLength(double a, double b, double theta);

/// The wire's path at one flexion, independent of qbar (quantities in K).
struct CamGeometry {
  Eigen::Vector2d p_KC = Eigen::Vector2d::Zero();  ///< tangent point C (m).
  double theta = 0.0;           ///< parametric angle of C on the cam, continuous in q (rad).
  double free_length = 0.0;     ///< |A - C| (m).
  double path_length = 0.0;     ///< |A - C| - S(theta): wire length up to a constant (m).
  double lever_arm = 0.0;       ///< d(path_length)/dq = distance of the wire from the axis (m).
  double lever_arm_rate = 0.0;  ///< d^2(path_length)/dq^2 (m/rad).
};

/// Exact wire geometry at flexion q (rad) for cam semi-axes a, b (m) and angle phi0 (rad): the
/// tangent point in closed form (tangent from A to the ellipse, paper eqs. 2-4), the arc by
/// EllipseArcLength(), the lever arm and its derivative analytically. Throws std::invalid_argument
/// if a or b is negative or A is not outside the cam.
CamGeometry EvaluateCamGeometry(const CamKneeParams& params, double a, double b, double phi0,
                                double q);

/// Spring state at one flexion.
struct CamKneeState {
  double elongation = 0.0;   ///< dl (m).
  double lever_arm = 0.0;    ///< d(dl)/dq (m).
  double force = 0.0;        ///< wire tension k_s max(dl, 0) (N).
  double energy = 0.0;       ///< E = k_s/2 max(dl, 0)^2 (J).
  double torque = 0.0;       ///< tau_s = -k_s max(dl, 0) d(dl)/dq about z_K (N m).
  double torque_rate = 0.0;  ///< d(tau_s)/dq (N m/rad).
};

/// Exact spring state at flexion q (rad). Solves for the tangent point twice (at q and qbar); for
/// tests and table building, not for the simulation step.
CamKneeState EvaluateCamKnee(const CamKneeParams& params, const CamDesign& design, double q);

/// tau_s(q) of one design, tabulated when the design is set: dl(q) sampled exactly (value, lever
/// arm and its rate) at the nodes of an engine::JointSpringTable, whose quintic Hermite
/// interpolant gives the torque -k_s max(dl, 0) d(dl)/dq, exactly -dE/dq of the table's own energy,
/// with its only kink at dl = 0 as in the exact model. Outside [q_min, q_max] dl continues
/// linearly. With the default range, matches EvaluateCamKnee() to 1e-6 |tau| + 1e-6 N m for
/// designs inside CamDesignBounds{} that satisfy the aspect-ratio constraint (tested; the worst
/// case, a = 4 b, is at 0.03 of that tolerance). No heap allocation anywhere; Torque() is O(1).
class CamKneeTable {
 public:
  static constexpr int kNumSegments = engine::JointSpringTable::kNumSegments;

  /// The rigid baseline (zero torque) with default params.
  CamKneeTable();
  /// Tabulates `design` (see SetDesign()).
  CamKneeTable(const CamKneeParams& params, const CamDesign& design);

  /// Rebuilds the table for `design`: kNumSegments + 1 exact evaluations (once per episode).
  /// Throws std::invalid_argument (and leaves the table as it was) for an impossible geometry.
  void SetDesign(const CamKneeParams& params, const CamDesign& design);

  /// tau_s(q) (N m) at flexion q (rad). O(1), no allocation; inline for the simulation step.
  double Torque(double q) const { return spring_.Torque(q); }
  /// Full spring state at flexion q (rad) from the table.
  CamKneeState Evaluate(double q) const;

  const CamDesign& design() const { return design_; }
  /// The table in the form the engine steps with (engine::Data::knee_spring).
  const engine::JointSpringTable& spring() const { return spring_; }

 private:
  CamDesign design_;
  engine::JointSpringTable spring_;
};

/// Gives each leg l of `data` the spring of designs[l] (rigid baseline: no spring), through
/// Model::knee_flexion_sign. Legs whose designs differ only in q_bar share one geometry
/// evaluation (q_bar only shifts L0), so a per-leg q_bar costs no more than one design:
/// kNumSegments + 1 exact evaluations (~0.2 ms) once per episode. Throws std::invalid_argument,
/// leaving data unchanged, for an impossible geometry (it does not check the design space: see
/// CheckCamDesign()).
void SetCamDesign(const CamKneeParams& params, const std::array<CamDesign, 4>& designs,
                  engine::Data* data);
/// The same design on all four knees.
void SetCamDesign(const CamKneeParams& params, const CamDesign& design, engine::Data* data);

/// Box bounds of the design space, d = [qbar, a, b, phi0] (rad, m, m, rad). The cam is symmetric
/// under a half turn, so phi0 in [-pi/2, pi/2] covers every orientation.
struct CamDesignBounds {
  Eigen::Vector4d lower{0.0, 0.0, 0.0, -1.5707963267948966};
  Eigen::Vector4d upper{1.5, 0.10, 0.10, 1.5707963267948966};
};

inline constexpr int kNumCamConstraints = 6;
using CamConstraints = Eigen::Matrix<double, kNumCamConstraints, 1>;

/// Names of the constraints, in the order of EvaluateCamConstraints().
const std::array<std::string_view, kNumCamConstraints>& CamConstraintNames();

/// Constraints c(d) >= 0, each dimensionless (a fraction of its limit):
///   [0] cam_along_shank  1 - sqrt(a^2 cos^2 phi0 + b^2 sin^2 phi0) / max_cam_along_shank
///   [1] cam_across_shank 1 - sqrt(a^2 sin^2 phi0 + b^2 cos^2 phi0) / max_cam_across_shank
///   [2] cam_aspect_ratio (min(a, b) - min_aspect_ratio max(a, b)) / max_cam_along_shank
///       (0 for the rigid baseline; a flat cam bends the wire sharply and its torque jumps)
///   [3] free_wire        1 - (max(a, b) + min_free_wire) / |A|
///   [4] spring_travel    1 - max_q dl / max_spring_travel over [q_min, q_rated_max]
///   [5] spring_force     1 - k_s max_q dl / max_spring_force over [q_min, q_rated_max]
/// Spring terms are evaluated only when [3] holds (otherwise they are set to -1).
CamConstraints EvaluateCamConstraints(const CamKneeParams& params, const CamDesign& design);

/// True if `design` is inside `bounds` and all constraints are >= 0.
bool IsFeasibleCamDesign(const CamKneeParams& params, const CamDesign& design,
                         const CamDesignBounds& bounds = {});

/// Throws std::invalid_argument naming the first bound or constraint `design` violates.
void CheckCamDesign(const CamKneeParams& params, const CamDesign& design,
                    const CamDesignBounds& bounds = {});

/// First-principles circular cam (paper Sec. IV-B): the radius r (m) for which a circle (a = b = r)
/// with rest angle q_bar (rad) and stiffness k_s (N/m) gives |tau_s| = k_s r^2 (q - q_bar) equal
/// to knee_torque (N m, > 0), the torque that holds the standing robot at flexion q (rad):
/// r = sqrt(knee_torque / (k_s (q - q_bar))). Throws std::invalid_argument unless q > q_bar,
/// knee_torque > 0 and k_s > 0.
double FirstPrinciplesCamRadius(double knee_torque, double q, double q_bar, double k_s);

/// The paper's first-principles design (Sec. IV-B) for `model`: the circular cam with q_bar = 0
/// whose spring alone holds the static standing robot in pose q_joints: r from
/// FirstPrinciplesCamRadius() with the knee torque of StaticStandingTorque() (robots/standing.h)
/// in flexion coordinates, averaged over the legs, at the mean knee flexion of the pose. (The
/// paper's ANYmal stood at 1.3 rad of flexion, giving r = 9.02 cm; ANYmal C's standing pose flexes
/// the knees by 0.8 rad.) Throws std::invalid_argument if the pose does not load the knees in
/// flexion.
CamDesign FirstPrinciplesCamDesign(const engine::Model& model, const CamKneeParams& params,
                                   const engine::VecJ& q_joints);

}  // namespace springbok::robots
