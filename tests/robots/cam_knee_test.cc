#include "robots/cam_knee.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace springbok::robots {
namespace {

constexpr double kPi = std::numbers::pi;

// Random design inside CamDesignBounds{} with a non-degenerate cam that satisfies the
// aspect-ratio constraint (the designs the table's accuracy is promised for).
CamDesign RandomDesign(std::mt19937_64* rng) {
  const CamKneeParams params;
  const CamDesignBounds bounds;
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  CamDesign d;
  do {
    const Eigen::Vector4d x(u01(*rng), u01(*rng), u01(*rng), u01(*rng));
    d = CamDesign::FromVector(bounds.lower + x.cwiseProduct(bounds.upper - bounds.lower));
  } while (std::min(d.a, d.b) < std::max(params.min_aspect_ratio * std::max(d.a, d.b), 0.005));
  return d;
}

std::string DesignString(const CamDesign& d) {
  return "design [" + std::to_string(d.q_bar) + ", " + std::to_string(d.a) + ", " +
         std::to_string(d.b) + ", " + std::to_string(d.phi0) + "]";
}

// Flexions on a uniform grid over [q_min, q_max], n points.
std::vector<double> Grid(const CamKneeParams& params, int n) {
  std::vector<double> q(n);
  for (int i = 0; i < n; ++i) q[i] = params.q_min + (params.q_max - params.q_min) * i / (n - 1);
  return q;
}

// (1) tau_s = -dE/dq with E = k_s/2 max(dl, 0)^2, by central differences, for the exact model
// and for the table.
TEST(CamKneeTest, TorqueIsMinusEnergyGradient) {
  const CamKneeParams params;
  std::mt19937_64 rng(1);
  const double h = 1e-5;
  for (int trial = 0; trial < 100; ++trial) {
    const CamDesign design = RandomDesign(&rng);
    const CamKneeTable table(params, design);
    for (double q : Grid(params, 141)) {
      if (std::abs(q - design.q_bar) < 2.0 * h) continue;  // E'' jumps at the rest angle
      const double tau = EvaluateCamKnee(params, design, q).torque;
      const double dE = (EvaluateCamKnee(params, design, q + h).energy -
                         EvaluateCamKnee(params, design, q - h).energy) /
                        (2.0 * h);
      ASSERT_NEAR(tau, -dE, 1e-6 * std::abs(tau) + 1e-8) << "trial " << trial << " q " << q;
      if (q - h < params.q_min || q + h > params.q_max) continue;  // E'' jumps at the ends
      const double tau_table = table.Torque(q);
      const double dE_table =
          (table.Evaluate(q + h).energy - table.Evaluate(q - h).energy) / (2 * h);
      ASSERT_NEAR(tau_table, -dE_table, 1e-6 * std::abs(tau_table) + 1e-8)
          << "trial " << trial << " q " << q;
    }
  }
}

// (2) A circle a = b = r: dl = r (q - qbar), so tau_s = -k_s r^2 (q - qbar) beyond qbar.
TEST(CamKneeTest, CircleIsLinearTorsionSpring) {
  const CamKneeParams params;
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> radius(0.005, 0.10), angle(-kPi, kPi), rest(0.0, 1.5);
  for (int trial = 0; trial < 20; ++trial) {
    const double r = radius(rng);
    const CamDesign design{.q_bar = rest(rng), .a = r, .b = r, .phi0 = angle(rng)};
    const double k_s = params.spring_stiffness;
    for (double q : Grid(params, 281)) {
      const CamKneeState s = EvaluateCamKnee(params, design, q);
      const double expected = q > design.q_bar ? -k_s * r * r * (q - design.q_bar) : 0.0;
      ASSERT_NEAR(s.torque, expected, 1e-9 * std::abs(expected) + 1e-12) << "q " << q;
      ASSERT_NEAR(s.lever_arm, r, 1e-15);
      ASSERT_NEAR(s.elongation, r * (q - design.q_bar), 1e-15);
    }
  }
}

// (3) The rigid baseline a = b = 0 gives exactly zero torque.
TEST(CamKneeTest, RigidBaselineHasNoTorque) {
  const CamKneeParams params;
  const CamKneeTable table(params, CamDesign{.q_bar = 0.7});
  const CamKneeTable default_table;
  for (double q : Grid(params, 501)) {
    EXPECT_EQ(EvaluateCamKnee(params, CamDesign{.q_bar = 0.7}, q).torque, 0.0);
    EXPECT_EQ(table.Torque(q), 0.0);
    EXPECT_EQ(default_table.Torque(q), 0.0);
  }
  EXPECT_EQ(table.Torque(-0.5), 0.0);
  EXPECT_EQ(table.Torque(3.5), 0.0);
}

// (3) The wire only pulls and resists flexion beyond qbar; the torque is continuous in q.
TEST(CamKneeTest, PullOnlyAndContinuous) {
  const CamKneeParams params;
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 50; ++trial) {
    const CamDesign design = RandomDesign(&rng);
    const CamKneeTable table(params, design);
    double previous = EvaluateCamKnee(params, design, params.q_min).torque;
    const std::vector<double> grid = Grid(params, 2001);
    for (double q : grid) {
      const CamKneeState s = EvaluateCamKnee(params, design, q);
      EXPECT_GT(s.lever_arm, 0.0);
      EXPECT_GE(s.force, 0.0);
      if (q < design.q_bar) {
        EXPECT_LT(s.elongation, 0.0);
        EXPECT_EQ(s.torque, 0.0);
        EXPECT_EQ(table.Torque(q), 0.0);
      } else if (q > design.q_bar + 1e-9) {
        EXPECT_LT(s.torque, 0.0) << "q " << q;  // extends the knee
        EXPECT_LT(table.Torque(q), 0.0) << "q " << q;
      }
      // Lipschitz bound between neighbouring grid points: no jumps.
      const double dq = grid[1] - grid[0];
      EXPECT_LE(std::abs(s.torque - previous), 1.01 * std::abs(s.torque_rate) * dq + 1e-3);
      previous = s.torque;
    }
    // Across the rest angle itself the torque leaves zero continuously, ~ k_s p^2 (q - qbar).
    EXPECT_NEAR(EvaluateCamKnee(params, design, design.q_bar + 1e-9).torque, 0.0, 1e-7);
    EXPECT_NEAR(table.Torque(design.q_bar + 1e-9), 0.0, 1e-7);
  }
}

// (4) The table matches the exact evaluation on a dense set of flexions.
TEST(CamKneeTest, TableMatchesExactEvaluation) {
  const CamKneeParams params;
  std::mt19937_64 rng(4);
  std::vector<CamDesign> designs = {PaperCamDesign(),
                                    CamDesign{.q_bar = 0.0, .a = 0.1, .b = 0.025, .phi0 = 0.3}};
  for (int trial = 0; trial < 60; ++trial) designs.push_back(RandomDesign(&rng));
  double worst = 0.0;
  for (const CamDesign& design : designs) {
    const CamKneeTable table(params, design);
    for (double q : Grid(params, 4001)) {
      const CamKneeState exact = EvaluateCamKnee(params, design, q);
      const CamKneeState interp = table.Evaluate(q);
      const double tol = 1e-6 * std::abs(exact.torque) + 1e-6;
      worst = std::max(worst, std::abs(interp.torque - exact.torque) / tol);
      ASSERT_NEAR(table.Torque(q), exact.torque, tol) << DesignString(design) << " q " << q;
      ASSERT_NEAR(table.Torque(q), interp.torque, 1e-12 * std::abs(interp.torque));
      ASSERT_NEAR(interp.elongation, exact.elongation, 1e-9);
      ASSERT_NEAR(interp.lever_arm, exact.lever_arm, 1e-8);
      ASSERT_NEAR(interp.torque_rate, exact.torque_rate, 1e-4 * std::abs(exact.torque_rate) + 1e-3);
    }
  }
  RecordProperty("worst_error_over_tolerance", std::to_string(worst));
  EXPECT_LT(worst, 0.1);  // a tenfold margin on the promised accuracy
}

// Beyond the tabulated range dl continues along its end tangent, so the torque stays continuous.
TEST(CamKneeTest, TableExtrapolatesContinuously) {
  const CamKneeParams params;
  const CamKneeTable table(params, PaperCamDesign());
  EXPECT_NEAR(table.Torque(params.q_max + 1e-9), table.Torque(params.q_max), 1e-6);
  EXPECT_LT(table.Torque(params.q_max + 0.2), table.Torque(params.q_max));
  EXPECT_EQ(table.Torque(params.q_min - 0.3), 0.0);
  // A diverged state stays visible instead of reading outside the table.
  EXPECT_TRUE(std::isnan(table.Torque(std::numeric_limits<double>::quiet_NaN())));
  EXPECT_THROW(EvaluateCamKnee(params, PaperCamDesign(), std::nan("")), std::invalid_argument);
}

// (5) The analytic lever arm is d(dl)/dq, and its analytic derivative matches too.
TEST(CamKneeTest, LeverArmIsElongationDerivative) {
  const CamKneeParams params;
  std::mt19937_64 rng(5);
  const double h = 1e-5;
  for (int trial = 0; trial < 50; ++trial) {
    const CamDesign d = RandomDesign(&rng);
    for (double q : Grid(params, 57)) {
      const CamGeometry g = EvaluateCamGeometry(params, d.a, d.b, d.phi0, q);
      const CamGeometry gp = EvaluateCamGeometry(params, d.a, d.b, d.phi0, q + h);
      const CamGeometry gm = EvaluateCamGeometry(params, d.a, d.b, d.phi0, q - h);
      ASSERT_NEAR(g.lever_arm, (gp.path_length - gm.path_length) / (2 * h), 1e-9);
      ASSERT_NEAR(g.lever_arm_rate, (gp.lever_arm - gm.lever_arm) / (2 * h), 1e-7);
      // The elongation has the same derivative (L0 is a constant).
      ASSERT_NEAR(EvaluateCamKnee(params, d, q).lever_arm,
                  (EvaluateCamKnee(params, d, q + h).elongation -
                   EvaluateCamKnee(params, d, q - h).elongation) /
                      (2 * h),
                  1e-9);
    }
  }
}

// The tangent point lies on the cam, the wire is tangent there, and it is on the pulling side.
TEST(CamKneeTest, TangentPointIsExact) {
  const CamKneeParams params;
  std::mt19937_64 rng(6);
  for (int trial = 0; trial < 50; ++trial) {
    const CamDesign d = RandomDesign(&rng);
    for (double q : Grid(params, 29)) {
      const CamGeometry g = EvaluateCamGeometry(params, d.a, d.b, d.phi0, q);
      const double phi = d.phi0 + q;
      Eigen::Matrix2d R;
      R << std::cos(phi), -std::sin(phi), std::sin(phi), std::cos(phi);
      const Eigen::Vector2d c = R.transpose() * g.p_KC;  // in the cam frame
      EXPECT_NEAR(c.x() * c.x() / (d.a * d.a) + c.y() * c.y() / (d.b * d.b), 1.0, 1e-13);
      // Tangent of the ellipse at theta, in K, is parallel to the wire.
      const Eigen::Vector2d t_K =
          R * Eigen::Vector2d(-d.a * std::sin(g.theta), d.b * std::cos(g.theta));
      const Eigen::Vector2d u = (params.p_KA - g.p_KC).normalized();
      EXPECT_NEAR(t_K.normalized().x() * u.y() - t_K.normalized().y() * u.x(), 0.0, 1e-13);
      EXPECT_LT(g.p_KC.x() * params.p_KA.y() - g.p_KC.y() * params.p_KA.x(), 0.0);
    }
  }
}

// (6) The arc length agrees with Gauss-Legendre quadrature of the ellipse's speed.
TEST(CamKneeTest, ArcLengthMatchesQuadrature) {
  // 5-point Gauss-Legendre on 4000 panels, summed in long double.
  const long double x[5] = {0.0L, 0.538469310105683091036L, -0.538469310105683091036L,
                            0.906179845938663992798L, -0.906179845938663992798L};
  const long double w[5] = {0.568888888888888888889L, 0.478628670499366468041L,
                            0.478628670499366468041L, 0.236926885056189087514L,
                            0.236926885056189087514L};
  auto quadrature = [&](double a, double b, double theta) {
    const int panels = 4000;
    const long double half = 0.5L * theta / panels;
    long double sum = 0.0L;
    for (int i = 0; i < panels; ++i) {
      const long double mid = (2 * i + 1) * half;
      for (int j = 0; j < 5; ++j) {
        const long double t = mid + half * x[j];
        sum += w[j] * half * std::hypot(a * std::sin(t), b * std::cos(t));
      }
    }
    return static_cast<double>(sum);
  };
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> axis(0.0, 0.1), angle(-9.0, 9.0);
  for (int trial = 0; trial < 20; ++trial) {
    const double a = axis(rng), b = axis(rng), theta = angle(rng);
    // libstdc++'s double ellint_2 is good to ~5e-13 relative (see cam_knee.cc).
    const double s_quad = quadrature(a, b, theta);
    EXPECT_NEAR(EllipseArcLength(a, b, theta), s_quad, 1e-12 * std::abs(s_quad) + 1e-17)
        << "a " << a << " b " << b << " theta " << theta;
  }
  // Full turns: the perimeter does not depend on which axis is the long one, and the integral
  // is additive over turns.
  const double perimeter = quadrature(3.0, 1.0, 2 * kPi);
  EXPECT_NEAR(EllipseArcLength(3.0, 1.0, 2 * kPi), perimeter, 1e-12 * perimeter);
  EXPECT_NEAR(EllipseArcLength(1.0, 3.0, 2 * kPi), perimeter, 1e-12 * perimeter);
  EXPECT_NEAR(EllipseArcLength(3.0, 1.0, 1.0 + 6 * kPi) - EllipseArcLength(3.0, 1.0, 1.0),
              3 * perimeter, 3e-12 * perimeter);
  EXPECT_EQ(EllipseArcLength(0.0, 0.0, 5.0), 0.0);
}

// (7) The design space accepts the rigid baseline and the paper's build, rejects bad cams.
TEST(CamKneeTest, ConstraintsRejectInfeasibleDesigns) {
  const CamKneeParams params;
  EXPECT_TRUE(IsFeasibleCamDesign(params, CamDesign{}));
  EXPECT_TRUE(IsFeasibleCamDesign(params, PaperCamDesign()));
  EXPECT_NO_THROW(CheckCamDesign(params, PaperCamDesign()));
  EXPECT_GT(EvaluateCamConstraints(params, PaperCamDesign()).minCoeff(), 0.0);
  // The paper's first-principles circle (Sec. IV-B).
  EXPECT_TRUE(IsFeasibleCamDesign(params, {.q_bar = 0.0, .a = 0.0902, .b = 0.0902, .phi0 = 0.0}));

  struct Case {
    CamDesign design;
    std::string violated;
  };
  const std::vector<Case> cases = {
      {{.q_bar = 0.3, .a = 0.2, .b = 0.2, .phi0 = 0.0}, "a = 0.2"},              // outside the box
      {{.q_bar = 0.3, .a = 0.098, .b = 0.05, .phi0 = 0.0}, "cam_along_shank"},   // too long
      {{.q_bar = 0.3, .a = 0.05, .b = 0.098, .phi0 = 0.0}, "cam_across_shank"},  // too wide
      {{.q_bar = 0.3, .a = 0.09, .b = 0.005, .phi0 = 0.0}, "cam_aspect_ratio"},  // a blade
      {{.q_bar = 0.0, .a = 0.094, .b = 0.094, .phi0 = 0.0}, "spring_travel"},    // 0.207 m at 2.2
  };
  for (const Case& c : cases) {
    EXPECT_FALSE(IsFeasibleCamDesign(params, c.design)) << c.violated;
    try {
      CheckCamDesign(params, c.design);
      ADD_FAILURE() << "accepted " << c.violated;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(c.violated), std::string::npos) << e.what();
    }
  }
  // The spring terms flip sign exactly where the peak elongation / force reaches the rating.
  const double dl_max =
      EvaluateCamKnee(params, PaperCamDesign(), params.q_rated_max).elongation;
  for (const double factor : {0.99, 1.01}) {
    CamKneeParams rated = params;
    rated.max_spring_force = factor * params.spring_stiffness * dl_max;
    const CamConstraints c = EvaluateCamConstraints(rated, PaperCamDesign());
    EXPECT_NEAR(c[5], 1.0 - 1.0 / factor, 1e-12);
    EXPECT_GT(c.head<5>().minCoeff(), 0.0);
    rated = params;
    rated.max_spring_travel = factor * dl_max;
    EXPECT_NEAR(EvaluateCamConstraints(rated, PaperCamDesign())[4], 1.0 - 1.0 / factor, 1e-12);
    EXPECT_EQ(IsFeasibleCamDesign(rated, PaperCamDesign()), factor > 1.0);
  }
}

// Paper Sec. IV-B: gravity compensation at 1.3 rad with qbar = 0 gives r = 9.02 cm.
TEST(CamKneeTest, FirstPrinciplesRadius) {
  const CamKneeParams params;
  const double k_s = params.spring_stiffness;
  const double r_paper = 0.0902;
  const double tau_hold = k_s * r_paper * r_paper * 1.3;  // the torque the paper's r implies
  EXPECT_NEAR(tau_hold, 43.94, 0.01);
  const double r = FirstPrinciplesCamRadius(tau_hold, 1.3, 0.0, k_s);
  EXPECT_NEAR(r, r_paper, 1e-12);
  // The exact cam model with that circle holds the same torque at 1.3 rad.
  const CamDesign circle{.q_bar = 0.0, .a = r, .b = r, .phi0 = 0.0};
  EXPECT_NEAR(EvaluateCamKnee(params, circle, 1.3).torque, -tau_hold, 1e-9);
  // With a rest angle the stiffness acts on q - qbar only.
  const double r_bar = FirstPrinciplesCamRadius(tau_hold, 1.3, 0.4, k_s);
  EXPECT_NEAR(k_s * r_bar * r_bar * 0.9, tau_hold, 1e-9);
  const CamDesign shifted{.q_bar = 0.4, .a = r_bar, .b = r_bar, .phi0 = 0.0};
  EXPECT_NEAR(EvaluateCamKnee(params, shifted, 1.3).torque, -tau_hold, 1e-9);
  EXPECT_THROW(FirstPrinciplesCamRadius(tau_hold, 0.2, 0.3, k_s), std::invalid_argument);
  EXPECT_THROW(FirstPrinciplesCamRadius(-1.0, 1.3, 0.0, k_s), std::invalid_argument);
}

TEST(CamKneeTest, KneeFlexionAndErrors) {
  EXPECT_EQ(KneeFlexion(-0.8, -1.0), 0.8);
  EXPECT_EQ(KneeFlexion(0.8, 1.0), 0.8);
  const CamKneeParams params;
  EXPECT_THROW(EvaluateCamGeometry(params, -0.01, 0.05, 0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(EvaluateCamGeometry(params, 0.3, 0.3, 0.0, 1.0), std::invalid_argument);
  // A design that throws leaves a table unchanged.
  CamKneeTable table(params, PaperCamDesign());
  const double before = table.Torque(1.3);
  EXPECT_THROW(table.SetDesign(params, CamDesign{.q_bar = 0.3, .a = 0.25, .b = 0.1}),
               std::invalid_argument);
  EXPECT_EQ(table.Torque(1.3), before);
  EXPECT_EQ(table.design().a, PaperCamDesign().a);
  const CamDesign d = CamDesign::FromVector(PaperCamDesign().ToVector());
  EXPECT_EQ(d.ToVector(), PaperCamDesign().ToVector());
}

}  // namespace
}  // namespace springbok::robots
