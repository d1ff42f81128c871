#include "robots/cam_knee.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

#include "robots/standing.h"

namespace springbok::robots {
namespace {

using Eigen::Vector2d;

constexpr double kPi = std::numbers::pi;

// 2D cross product (z component), u x v.
double Cross(const Vector2d& u, const Vector2d& v) { return u.x() * v.y() - u.y() * v.x(); }

// Arc length along one ellipse c(t) = (a cos t, b sin t), with its modulus and complete integral
// computed once. With k the modulus, E(phi | k) = int_0^phi sqrt(1 - k^2 sin^2 s) ds
// (std::ellint_2) and E(k) = E(pi/2 | k) (std::comp_ellint_2):
//   a > b: sqrt(a^2 sin^2 t + b^2 cos^2 t) = a sqrt(1 - k^2 cos^2 t), k^2 = 1 - b^2/a^2, and with
//          t = s + pi/2, S(theta) = a [E(theta - pi/2 | k) + E(k)];
//   a < b: sqrt(a^2 sin^2 t + b^2 cos^2 t) = b sqrt(1 - k^2 sin^2 t), k^2 = 1 - a^2/b^2, and
//          S(theta) = b E(theta | k);
//   a = b: S(theta) = a theta.
// E(phi | k) is reduced to |phi| <= pi/2 here with E(phi + n pi) = E(phi) + 2 n E(k), so that the
// result does not depend on how a library treats large angles. libstdc++ 12's double ellint_2 is
// good to 5e-13 relative for k up to 0.99 (measured against long double quadrature); its long
// double version is 2e-15 but four times slower.
class EllipseArc {
 public:
  EllipseArc(double a, double b) : scale_(std::max(a, b)) {
    if (a == b) return;  // circle, and the point a = b = 0: S = a theta
    modulus_ = std::sqrt((scale_ - std::min(a, b)) * (a + b)) / scale_;
    complete_ = std::comp_ellint_2(modulus_);
    shift_ = a > b ? 0.5 * kPi : 0.0;
    offset_ = a > b ? 1.0 : 0.0;
  }

  // S(theta) (m) for any real theta (rad).
  double operator()(double theta) const {
    if (modulus_ == 0.0) return scale_ * theta;
    const double phi = theta - shift_;
    const double n = std::nearbyint(phi / kPi);
    return scale_ * (std::ellint_2(modulus_, phi - n * kPi) + (2.0 * n + offset_) * complete_);
  }

 private:
  double scale_;           // max(a, b) (m)
  double modulus_ = 0.0;   // k; 0 for a circle
  double complete_ = 0.0;  // E(k)
  double shift_ = 0.0;     // pi/2 if a > b (rad)
  double offset_ = 0.0;    // multiples of E(k) in S(0) - E(-shift): 1 if a > b
};

void ThrowInvalid(const std::string& what) { throw std::invalid_argument("cam_knee: " + what); }

std::string DesignString(const CamDesign& d) {
  std::ostringstream os;
  os.precision(6);
  os << "[q_bar=" << d.q_bar << ", a=" << d.a << ", b=" << d.b << ", phi0=" << d.phi0 << "]";
  return os.str();
}

// EvaluateCamGeometry() with the cam's arc-length constants precomputed.
CamGeometry Geometry(const CamKneeParams& params, double a, double b, double phi0,
                     const EllipseArc& arc, double q) {
  if (!(a >= 0.0) || !(b >= 0.0)) {
    ThrowInvalid("cam semi-axes must be >= 0, got a=" + std::to_string(a) +
                 ", b=" + std::to_string(b));
  }
  if (!std::isfinite(q)) ThrowInvalid("flexion q = " + std::to_string(q) + " is not finite");
  const Vector2d& p_KA = params.p_KA;
  const double l_a = p_KA.norm();
  CamGeometry g;
  if (a == 0.0 && b == 0.0) {
    // Rigid baseline: the wire ends on the knee axis, its length never changes.
    g.free_length = l_a;
    g.path_length = l_a;
    return g;
  }
  const double phi = phi0 + q;

  // Polar angle of A in the cam frame, continuous in q.
  const double alpha = std::atan2(p_KA.y(), p_KA.x()) - phi;
  const double ca = std::cos(alpha);
  const double sa = std::sin(alpha);

  // A lies on the tangent at c(theta) = (a cos theta, b sin theta) when
  //   x_A cos(theta) / a + y_A sin(theta) / b = 1, i.e. X cos(theta) + Y sin(theta) = a b
  // with (X, Y) = |A| (b cos alpha, a sin alpha) = R (cos psi, sin psi). Then
  // cos(theta - psi) = a b / R, two roots theta = psi -+ delta.
  const double ab = a * b;
  const double r_big = l_a * std::hypot(b * ca, a * sa);
  if (!(r_big > ab)) {
    ThrowInvalid("spring anchor A (|A|=" + std::to_string(l_a) + " m) is not outside the cam (a=" +
                 std::to_string(a) + ", b=" + std::to_string(b) + ")");
  }
  // psi next to alpha: psi - alpha is the angle from (ca, sa) to (b ca, a sa), in (-pi/2, pi/2).
  const double psi = alpha + std::atan2((a - b) * sa * ca, b * ca * ca + a * sa * sa);
  const double delta = std::atan2(std::sqrt((r_big - ab) * (r_big + ab)), ab);
  // The pulling side: (c x A_cam)_z = R sin(psi - theta) < 0 needs theta = psi + delta.
  g.theta = psi + delta;

  const double cp = std::cos(phi);
  const double sp = std::sin(phi);
  const double cx = a * std::cos(g.theta);
  const double cy = b * std::sin(g.theta);
  g.p_KC = Vector2d(cp * cx - sp * cy, sp * cx + cp * cy);

  // Free wire from C to A, unit direction u.
  const Vector2d d_CA = p_KA - g.p_KC;
  g.free_length = d_CA.norm();
  const Vector2d u = d_CA / g.free_length;

  // Flexing by dq rotates the cam under the wire: theta decreases and the wrapped arc
  // S(theta_attach) - S(theta) grows, so path_length = |A - C| - S(theta) + const.
  g.path_length = g.free_length - arc(g.theta);

  // Virtual work: d(path)/dq is the wire's moment arm, p = (u x p_KC)_z = distance of the wire
  // line from the knee axis (paper eq. 1 with |F_s| = 1).
  g.lever_arm = Cross(u, g.p_KC);
  // Write the wire line as {x : n . x = h(n)}, n = (cos gamma, sin gamma) its normal and
  // h(n) = sqrt(a^2 cos^2(gamma - phi) + b^2 sin^2(gamma - phi)) the cam's support function;
  // p = n . A. Differentiating n . A = h(n) at fixed A gives
  //   dp/dq = (u . A)(u . C) / |A - C|.
  g.lever_arm_rate = u.dot(p_KA) * u.dot(g.p_KC) / g.free_length;
  return g;
}

}  // namespace

CamDesign PaperCamDesign() { return {.q_bar = 0.36, .a = 0.081, .b = 0.060, .phi0 = 0.0}; }

double EllipseArcLength(double a, double b, double theta) { return EllipseArc(a, b)(theta); }

CamGeometry EvaluateCamGeometry(const CamKneeParams& params, double a, double b, double phi0,
                                double q) {
  return Geometry(params, a, b, phi0, EllipseArc(a, b), q);
}

CamKneeState EvaluateCamKnee(const CamKneeParams& params, const CamDesign& design, double q) {
  const EllipseArc arc(design.a, design.b);
  const CamGeometry g = Geometry(params, design.a, design.b, design.phi0, arc, q);
  const CamGeometry g_bar = Geometry(params, design.a, design.b, design.phi0, arc, design.q_bar);
  const double k_s = params.spring_stiffness;
  CamKneeState s;
  s.elongation = g.path_length - g_bar.path_length;  // L0 = path_length(qbar)
  s.lever_arm = g.lever_arm;
  const double stretch = std::max(s.elongation, 0.0);
  s.force = k_s * stretch;
  s.energy = 0.5 * k_s * stretch * stretch;
  s.torque = -s.force * g.lever_arm;
  const double taut = s.elongation > 0.0 ? 1.0 : 0.0;
  s.torque_rate = -k_s * (taut * g.lever_arm * g.lever_arm + stretch * g.lever_arm_rate);
  return s;
}

CamKneeTable::CamKneeTable() : CamKneeTable(CamKneeParams{}, CamDesign{}) {}

CamKneeTable::CamKneeTable(const CamKneeParams& params, const CamDesign& design) {
  SetDesign(params, design);
}

namespace {

using SpringNodes = std::array<engine::JointSpringTable::Node, engine::JointSpringTable::kNumNodes>;

void CheckRange(const CamKneeParams& params) {
  if (!(params.q_max > params.q_min)) {
    ThrowInvalid("q_max (" + std::to_string(params.q_max) + ") must exceed q_min (" +
                 std::to_string(params.q_min) + ")");
  }
}

// The wire's path length (up to a constant), lever arm and its rate at the table's nodes, for the
// cam of `design` (q_bar unused).
SpringNodes PathNodes(const CamKneeParams& params, const CamDesign& design) {
  const double h = (params.q_max - params.q_min) / CamKneeTable::kNumSegments;
  const EllipseArc arc(design.a, design.b);
  SpringNodes nodes;
  for (int i = 0; i <= CamKneeTable::kNumSegments; ++i) {
    const double q = i == CamKneeTable::kNumSegments ? params.q_max : params.q_min + i * h;
    const CamGeometry g = Geometry(params, design.a, design.b, design.phi0, arc, q);
    nodes[i] = {g.path_length, g.lever_arm, g.lever_arm_rate};
  }
  return nodes;
}

// dl = path - L0 with L0 = path(q_bar), so that dl(q_bar) = 0.
void ShiftToRestAngle(const CamKneeParams& params, const CamDesign& design, SpringNodes* nodes) {
  const EllipseArc arc(design.a, design.b);
  const double path_bar =
      Geometry(params, design.a, design.b, design.phi0, arc, design.q_bar).path_length;
  for (engine::JointSpringTable::Node& n : *nodes) n.dl -= path_bar;
}

}  // namespace

void CamKneeTable::SetDesign(const CamKneeParams& params, const CamDesign& design) {
  CheckRange(params);
  // Nodes are built first and committed at the end, so that a throwing design leaves the table as
  // it was.
  SpringNodes nodes = PathNodes(params, design);
  ShiftToRestAngle(params, design, &nodes);
  design_ = design;
  spring_.Set(params.spring_stiffness, params.q_min, params.q_max, nodes);
}

void SetCamDesign(const CamKneeParams& params, const std::array<CamDesign, 4>& designs,
                  engine::Data* data) {
  CheckRange(params);
  std::array<engine::JointSpringTable, engine::kNumLegs> springs;
  std::array<SpringNodes, engine::kNumLegs> paths;
  for (int l = 0; l < engine::kNumLegs; ++l) {
    const CamDesign& d = designs[l];
    if (d.a == 0.0 && d.b == 0.0) continue;  // rigid baseline: no spring
    int same = -1;                           // an earlier leg with the same cam
    for (int k = 0; k < l && same < 0; ++k) {
      const CamDesign& e = designs[k];
      if (e.a == d.a && e.b == d.b && e.phi0 == d.phi0) same = k;
    }
    paths[l] = same >= 0 ? paths[same] : PathNodes(params, d);
    SpringNodes nodes = paths[l];
    ShiftToRestAngle(params, d, &nodes);
    springs[l].Set(params.spring_stiffness, params.q_min, params.q_max, nodes);
  }
  data->knee_spring = springs;
}

void SetCamDesign(const CamKneeParams& params, const CamDesign& design, engine::Data* data) {
  SetCamDesign(params, {design, design, design, design}, data);
}

CamKneeState CamKneeTable::Evaluate(double q) const {
  double dl, dl_dq, d2l_dq2;
  spring_.Interpolate(q, &dl, &dl_dq, &d2l_dq2);
  const double k_s = spring_.stiffness();
  CamKneeState s;
  s.elongation = dl;
  s.lever_arm = dl_dq;
  const double stretch = std::max(dl, 0.0);
  s.force = k_s * stretch;
  s.energy = 0.5 * k_s * stretch * stretch;
  s.torque = -s.force * dl_dq;
  const double taut = dl > 0.0 ? 1.0 : 0.0;
  s.torque_rate = -k_s * (taut * dl_dq * dl_dq + stretch * d2l_dq2);
  return s;
}

const std::array<std::string_view, kNumCamConstraints>& CamConstraintNames() {
  static constexpr std::array<std::string_view, kNumCamConstraints> kNames = {
      "cam_along_shank", "cam_across_shank", "cam_aspect_ratio",
      "free_wire",       "spring_travel",    "spring_force"};
  return kNames;
}

CamConstraints EvaluateCamConstraints(const CamKneeParams& params, const CamDesign& design) {
  const double a = design.a;
  const double b = design.b;
  const double c0 = std::cos(design.phi0);
  const double s0 = std::sin(design.phi0);
  const double big = std::max(a, b);
  CamConstraints c;
  // Half-extents of the rotated ellipse along and across the shank axis.
  c[0] = 1.0 - std::sqrt(a * a * c0 * c0 + b * b * s0 * s0) / params.max_cam_along_shank;
  c[1] = 1.0 - std::sqrt(a * a * s0 * s0 + b * b * c0 * c0) / params.max_cam_across_shank;
  c[2] = (std::min(a, b) - params.min_aspect_ratio * big) / params.max_cam_along_shank;
  c[3] = 1.0 - (big + params.min_free_wire) / params.p_KA.norm();
  if (c[3] < 0.0 || a < 0.0 || b < 0.0) {
    c[4] = c[5] = -1.0;
    return c;
  }
  // The lever arm is positive, so dl is increasing and its maximum is at q_rated_max.
  const double dl_max =
      std::max(EvaluateCamKnee(params, design, params.q_rated_max).elongation, 0.0);
  c[4] = 1.0 - dl_max / params.max_spring_travel;
  c[5] = 1.0 - params.spring_stiffness * dl_max / params.max_spring_force;
  return c;
}

bool IsFeasibleCamDesign(const CamKneeParams& params, const CamDesign& design,
                         const CamDesignBounds& bounds) {
  const Eigen::Vector4d d = design.ToVector();
  if ((d.array() < bounds.lower.array()).any() || (d.array() > bounds.upper.array()).any() ||
      !d.allFinite()) {
    return false;
  }
  return (EvaluateCamConstraints(params, design).array() >= 0.0).all();
}

void CheckCamDesign(const CamKneeParams& params, const CamDesign& design,
                    const CamDesignBounds& bounds) {
  static constexpr std::array<std::string_view, 4> kKeys = {"q_bar", "a", "b", "phi0"};
  const Eigen::Vector4d d = design.ToVector();
  for (int i = 0; i < 4; ++i) {
    if (!(d[i] >= bounds.lower[i] && d[i] <= bounds.upper[i])) {
      std::ostringstream os;
      os << "design " << DesignString(design) << ": " << kKeys[i] << " = " << d[i]
         << " is outside [" << bounds.lower[i] << ", " << bounds.upper[i] << "]";
      ThrowInvalid(os.str());
    }
  }
  const CamConstraints c = EvaluateCamConstraints(params, design);
  for (int i = 0; i < kNumCamConstraints; ++i) {
    if (!(c[i] >= 0.0)) {
      std::ostringstream os;
      os << "design " << DesignString(design) << " violates constraint " << CamConstraintNames()[i]
         << " (c = " << c[i] << " < 0)";
      ThrowInvalid(os.str());
    }
  }
}

double FirstPrinciplesCamRadius(double knee_torque, double q, double q_bar, double k_s) {
  if (!(q > q_bar) || !(knee_torque > 0.0) || !(k_s > 0.0)) {
    std::ostringstream os;
    os << "first-principles cam needs q > q_bar, knee_torque > 0, k_s > 0; got q = " << q
       << ", q_bar = " << q_bar << ", knee_torque = " << knee_torque << ", k_s = " << k_s;
    ThrowInvalid(os.str());
  }
  return std::sqrt(knee_torque / (k_s * (q - q_bar)));
}

CamDesign FirstPrinciplesCamDesign(const engine::Model& model, const CamKneeParams& params,
                                   const engine::VecJ& q_joints) {
  const engine::VecJ tau = StaticStandingTorque(model, q_joints);
  double hold = 0.0, flexion = 0.0;  // means over the legs, in flexion coordinates
  for (int l = 0; l < engine::kNumLegs; ++l) {
    const int j = engine::LegJoint(l, 2);
    const double sign = model.knee_flexion_sign[l];
    hold += -sign * tau[j] / engine::kNumLegs;  // the extending torque that holds the knee
    flexion += KneeFlexion(q_joints[j], sign) / engine::kNumLegs;
  }
  CamDesign design;
  design.a = design.b = FirstPrinciplesCamRadius(hold, flexion, 0.0, params.spring_stiffness);
  return design;
}

}  // namespace springbok::robots
