// Forward kinematics and foot Jacobians: the Jacobians against finite differences of the foot
// positions, body velocities against finite differences of the poses; the lane sine and cosine
// against std::sin and std::cos.
#include "engine/kinematics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "engine/leg_lanes.h"
#include "engine/step.h"
#include "robots/anymal_c.h"
#include "tests/support/random_state.h"

namespace springbok::engine {
namespace {

// Moves q along v for time h on the configuration manifold (the map Integrate uses); h < 0
// moves along -v.
VecQ Retract(const Model& model, const VecQ& q, const VecV& v_in, double h) {
  Model m = model;
  m.options.dt = std::abs(h);
  const VecV v = h < 0 ? VecV(-v_in) : v_in;
  Data d(m);
  d.q = q;
  d.v = v;
  Integrate(m, &d);
  return d.q;
}

// lanes::SinCos within 3e-16 of std::sin and std::cos (glibc's are within an ulp of the truth)
// over the whole range it computes itself, at the quadrant boundaries k pi / 4 (and their
// neighbours) where its reduction switches, and exactly std's beyond it.
TEST(KinematicsTest, LaneSinCosMatchesTheStandardLibrary) {
  using lanes::Lanes;
  double worst = 0.0;
  const auto check = [&](const Lanes& x) {
    Lanes s, c;
    lanes::SinCos(x, &s, &c);
    for (int l = 0; l < kNumLegs; ++l) {
      worst = std::max({worst, std::abs(s[l] - std::sin(x[l])), std::abs(c[l] - std::cos(x[l]))});
    }
  };
  constexpr int kSteps = 400000;  // 5e-5 rad apart over [-10, 10]
  for (int k = 0; k < kSteps; k += 4) {
    const auto at = [&](int m) { return -10.0 + 20.0 * m / kSteps; };
    check(Lanes{at(k), at(k + 1), at(k + 2), at(k + 3)});
  }
  for (int k = -12; k <= 12; ++k) {
    const double b = k * std::numbers::pi / 4.0;
    check(Lanes{b, std::nextafter(b, -20.0), std::nextafter(b, 20.0), -b});
  }
  check(Lanes{0.0, -0.0, 1e-300, lanes::kSinCosRange});
  EXPECT_LE(worst, 3e-16);
  // A lane out of range sends all four to std (the same values, bit for bit).
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const Lanes& x : {Lanes{0.3, 1e3, -2.0, 4.0}, Lanes{0.3, nan, -2.0, 4.0},
                         Lanes{std::numeric_limits<double>::infinity(), 1.0, 2.0, 3.0}}) {
    Lanes s, c;
    lanes::SinCos(x, &s, &c);
    for (int l = 0; l < kNumLegs; ++l) {
      if (std::isnan(x[l]) || std::isinf(x[l])) {
        EXPECT_TRUE(std::isnan(s[l]) && std::isnan(c[l]));
      } else {
        EXPECT_EQ(s[l], std::sin(x[l]));
        EXPECT_EQ(c[l], std::cos(x[l]));
      }
    }
  }
}

TEST(KinematicsTest, FootJacobianMatchesFiniteDifference) {
  const Model model = robots::AnymalC();
  Data data(model), plus(model), minus(model);
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    data.q = testing::RandomConfiguration(model, &rng);
    data.v = testing::RandomVelocity(&rng);
    ForwardKinematics(model, &data);
    FootJacobians(model, &data);
    // d/dh of the retraction at h = 0 is the generalised velocity itself.
    const double h = 1e-6;
    plus.q = Retract(model, data.q, data.v, h);
    minus.q = Retract(model, data.q, data.v, -h);
    ForwardKinematics(model, &plus);
    ForwardKinematics(model, &minus);
    for (int l = 0; l < kNumLegs; ++l) {
      const Vec3 fd = (plus.p_WF[l] - minus.p_WF[l]) / (2 * h);
      const Vec3 jac = data.J_foot_base[l] * data.v.head<6>() +
                       data.J_foot_leg[l] * data.v.segment<3>(6 + 3 * l);
      EXPECT_LT((jac - fd).norm(), 1e-5 * (1.0 + fd.norm())) << "leg " << l;
    }
  }
}

TEST(KinematicsTest, BodyVelocitiesMatchPoseDerivatives) {
  const Model model = robots::AnymalC();
  Data data(model), plus(model);
  std::mt19937_64 rng(12);
  data.q = testing::RandomConfiguration(model, &rng);
  data.v = testing::RandomVelocity(&rng);
  ForwardKinematics(model, &data);
  const double h = 1e-7;
  plus.q = Retract(model, data.q, data.v, h);
  ForwardKinematics(model, &plus);
  for (int b = 0; b < kNumBodies; ++b) {
    const Transform& X = data.X_WB[b];
    // Body twist from poses: w^ = R^T dR/dt, v = R^T dp/dt.
    const Mat3 W = X.R.transpose() * (plus.X_WB[b].R - X.R) / h;
    const Vec3 w(W(2, 1), W(0, 2), W(1, 0));
    const Vec3 v = X.R.transpose() * (plus.X_WB[b].p - X.p) / h;
    EXPECT_LT((w - data.v_body[b].ang).norm(), 1e-5) << "body " << b;
    EXPECT_LT((v - data.v_body[b].lin).norm(), 1e-5) << "body " << b;
  }
}

// ComputeReachBounds against sampled configurations: every corner of a box, every point of a
// capsule's end spheres and of a foot sphere on the line from the reference point, is within the
// bound of the base origin and of each joint that moves it.
TEST(KinematicsTest, ReachBoundsHoldOverRandomConfigurations) {
  const Model model = robots::AnymalC();
  const ReachBounds reach = ComputeReachBounds(model);
  Data data(model);
  std::mt19937_64 rng(5);
  double tightest_base = 0.0;
  for (int trial = 0; trial < 2000; ++trial) {
    data.q = testing::RandomConfiguration(model, &rng);
    ForwardKinematics(model, &data);
    // Farthest point of a ball (centre c, radius r) from p: |c - p| + r.
    const auto check = [&](int body, const Vec3& c_W, double r) {
      const double from_base = (c_W - data.X_WB[0].p).norm() + r;
      tightest_base = std::max(tightest_base, from_base);
      ASSERT_LE(from_base, reach.base + 1e-12) << "body " << body;
      if (body == 0) return;
      const int leg = LegOfJoint(body - 1);
      for (int b = LegBody(leg, 0); b <= body; ++b) {
        ASSERT_LE((c_W - data.X_WB[b].p).norm() + r, reach.joint[b - 1] + 1e-12)
            << "body " << body << " from joint " << b - 1;
      }
    };
    for (const CollisionShape& shape : model.collision_shapes) {
      const Transform X_WS = data.X_WB[shape.body] * shape.X_BS;
      if (shape.type == CollisionShape::Type::kBox) {
        for (int corner = 0; corner < 8; ++corner) {
          const Vec3 sign((corner & 1) ? 1.0 : -1.0, (corner & 2) ? 1.0 : -1.0,
                          (corner & 4) ? 1.0 : -1.0);
          check(shape.body, X_WS.ActPoint(shape.half_extents.cwiseProduct(sign)), 0.0);
        }
      } else {
        for (double end : {-1.0, 1.0}) {
          check(shape.body, X_WS.ActPoint(Vec3(0.0, 0.0, end * shape.half_length)), shape.radius);
        }
      }
    }
    for (int l = 0; l < kNumLegs; ++l) check(LegBody(l, 2), data.p_WF[l], model.foot_radius);
  }
  // Not vacuous: the base bound is reached to within a few centimetres.
  EXPECT_GT(tightest_base, reach.base - 0.1);
}

}  // namespace
}  // namespace springbok::engine
