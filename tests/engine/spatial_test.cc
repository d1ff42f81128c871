// Spatial algebra against its 6x6 matrix definitions (Featherstone 2008, ch. 2).
#include "engine/spatial.h"

#include <gtest/gtest.h>

#include <random>

namespace springbok::engine {
namespace {

class SpatialTest : public ::testing::Test {
 protected:
  Vec3 RandomVec3() { return Vec3(u_(rng_), u_(rng_), u_(rng_)); }
  Transform RandomTransform() {
    std::normal_distribution<double> n;
    const Eigen::Quaterniond quat(Eigen::Vector4d(n(rng_), n(rng_), n(rng_), n(rng_)).normalized());
    return {quat.toRotationMatrix(), RandomVec3()};
  }
  Inertia RandomInertia() {
    const Vec3 diag(0.1 + 0.5 * std::abs(u_(rng_)), 0.1 + 0.5 * std::abs(u_(rng_)),
                    0.1 + 0.5 * std::abs(u_(rng_)));
    const Mat3 R = RandomTransform().R;
    return Inertia::FromMassComInertia(1.0 + std::abs(u_(rng_)), RandomVec3(),
                                       R * diag.asDiagonal() * R.transpose());
  }
  Motion RandomMotion() { return {RandomVec3(), RandomVec3()}; }
  Force RandomForce() { return {RandomVec3(), RandomVec3()}; }

  std::mt19937_64 rng_{7};
  std::uniform_real_distribution<double> u_{-1.0, 1.0};
};

TEST_F(SpatialTest, MotionTransformMatchesMatrixAndInverse) {
  for (int i = 0; i < 50; ++i) {
    const Transform X = RandomTransform();
    const Motion m = RandomMotion();
    EXPECT_LT((X.Act(m).ToVector() - X.MotionMatrix() * m.ToVector()).norm(), 1e-13);
    EXPECT_LT((X.ActInv(X.Act(m)).ToVector() - m.ToVector()).norm(), 1e-13);
    EXPECT_LT((X.Inverse().Act(m).ToVector() - X.ActInv(m).ToVector()).norm(), 1e-13);
  }
}

TEST_F(SpatialTest, ForceTransformIsDualOfMotionTransform) {
  for (int i = 0; i < 50; ++i) {
    const Transform X = RandomTransform();
    const Motion m = RandomMotion();
    const Force f = RandomForce();
    // Power is frame independent: <X f, X m> = <f, m>.
    EXPECT_NEAR(X.Act(f).Dot(X.Act(m)), f.Dot(m), 1e-12);
    // X* = X^-T.
    const Mat6 Xf = X.MotionMatrix().inverse().transpose();
    EXPECT_LT((X.Act(f).ToVector() - Xf * f.ToVector()).norm(), 1e-12);
    EXPECT_LT((X.ActInv(X.Act(f)).ToVector() - f.ToVector()).norm(), 1e-13);
  }
}

TEST_F(SpatialTest, CompositionMatchesMatrixProduct) {
  const Transform A = RandomTransform(), B = RandomTransform();
  EXPECT_LT(((A * B).MotionMatrix() - A.MotionMatrix() * B.MotionMatrix()).norm(), 1e-13);
}

TEST_F(SpatialTest, CrossProductsMatchMatrixForms) {
  const Motion m1 = RandomMotion(), m2 = RandomMotion();
  const Force f = RandomForce();
  // crm(m) = [[w]x, [v]x; 0, [w]x] with (lin, ang) ordering; crf(m) = -crm(m)^T.
  Mat6 crm;
  crm << Skew(m1.ang), Skew(m1.lin), Mat3::Zero(), Skew(m1.ang);
  EXPECT_LT((Cross(m1, m2).ToVector() - crm * m2.ToVector()).norm(), 1e-14);
  EXPECT_LT((CrossStar(m1, f).ToVector() + crm.transpose() * f.ToVector()).norm(), 1e-14);
}

TEST_F(SpatialTest, InertiaMatchesMatrixAndTransformsCongruently) {
  for (int i = 0; i < 50; ++i) {
    const Inertia I = RandomInertia();
    const Motion m = RandomMotion();
    EXPECT_LT(((I * m).ToVector() - I.Matrix() * m.ToVector()).norm(), 1e-13);
    EXPECT_NEAR(I.KineticEnergy(m), 0.5 * m.ToVector().dot(I.Matrix() * m.ToVector()), 1e-13);
    // I_A = X^-T I_B X^-1 for X = X_AB acting on motions.
    const Transform X = RandomTransform();
    const Mat6 Xinv = X.MotionMatrix().inverse();
    const Mat6 expected = Xinv.transpose() * I.Matrix() * Xinv;
    EXPECT_LT((Act(X, I).Matrix() - expected).norm(), 1e-12);
    // Centre of mass and inertia about it survive the round trip.
    const Inertia back = Inertia::FromMassComInertia(I.mass, I.Com(), I.InertiaAboutCom());
    EXPECT_LT((back.Matrix() - I.Matrix()).norm(), 1e-13);
  }
}

TEST_F(SpatialTest, AxisAngleIsARotationAboutTheAxis) {
  const Vec3 axis = RandomVec3().normalized();
  const Mat3 R = AxisAngle(axis, 0.7);
  EXPECT_LT((R * R.transpose() - Mat3::Identity()).norm(), 1e-14);
  EXPECT_LT((R * axis - axis).norm(), 1e-14);
  EXPECT_LT((R - Eigen::AngleAxisd(0.7, axis).toRotationMatrix()).norm(), 1e-14);
}

}  // namespace
}  // namespace springbok::engine
