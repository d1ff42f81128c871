#include "learning/env/observation.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "robots/anymal_c.h"

namespace springbok::env {
namespace {

using engine::Vec3;

// The observation value of entry `name`, component i, for raw value `raw`.
float Expected(const char* name, int i, double raw, bool privileged = false) {
  const LayoutEntry& e =
      privileged ? FindEntry(kPrivilegedLayout, name) : FindEntry(kObservationLayout, name);
  EXPECT_LT(i, e.size);
  return e.scale * (static_cast<float>(raw) - e.shift);
}

float At(const std::array<float, kObsDim>& obs, const char* name, int i) {
  return obs[FindEntry(kObservationLayout, name).offset + i];
}
float AtP(const std::array<float, kPrivilegedDim>& p, const char* name, int i) {
  return p[FindEntry(kPrivilegedLayout, name).offset + i];
}

struct Fixture {
  engine::Model model = robots::AnymalC();
  engine::Data data{model};
  ObservationInputs in;
  std::array<float, kObsDim> obs;
  Fixture() {
    data.q = engine::NeutralConfiguration();
    data.q.tail<12>() = model.q_stand;
    data.v.setZero();
    data.q_target = model.q_stand;
    for (auto& h : in.joint_pos_err_hist) h.setZero();
    for (auto& h : in.joint_vel_hist) h.setZero();
    for (auto& h : in.joint_target_hist) h = model.q_stand;
    obs.fill(std::numeric_limits<float>::quiet_NaN());
  }
  void Write() { WriteObservation(model, data, in, obs.data()); }
};

TEST(ObservationTest, LayoutSizesAndNamesAreUnique) {
  std::set<std::string> names;
  int total = 0;
  for (const auto& e : kObservationLayout) {
    names.insert(e.name);
    total += e.size;
  }
  EXPECT_EQ(total, 133);
  EXPECT_EQ(names.size(), kObservationLayout.size());
  total = 0;
  for (const auto& e : kPrivilegedLayout) total += e.size;
  EXPECT_EQ(total, 46);
  total = 0;
  for (const auto& e : kActionLayout) total += e.size;
  EXPECT_EQ(total, 16);
  EXPECT_EQ(FindEntry(kPrivilegedLayout, "design").size, 7);
  EXPECT_EQ(FindEntry(kPrivilegedLayout, "link_mass").size, 13);
  EXPECT_THROW(FindEntry(kObservationLayout, "nope"), std::out_of_range);
}

// A robot rolled by theta about x sees gravity at (0, -sin theta, -cos theta) in B; pitched by
// theta about y at (sin theta, 0, -cos theta).
TEST(ObservationTest, GravityOfRotatedBase) {
  const double th = 0.3;
  Fixture f;
  f.data.q.segment<4>(3) << std::cos(th / 2), std::sin(th / 2), 0.0, 0.0;
  f.Write();
  EXPECT_NEAR(At(f.obs, "gravity", 0), 0.0f, 1e-7);
  EXPECT_NEAR(At(f.obs, "gravity", 1), Expected("gravity", 1, -std::sin(th)), 1e-7);
  EXPECT_NEAR(At(f.obs, "gravity", 2), Expected("gravity", 2, -std::cos(th)), 1e-7);
  f.data.q.segment<4>(3) << std::cos(th / 2), 0.0, std::sin(th / 2), 0.0;
  f.Write();
  EXPECT_NEAR(At(f.obs, "gravity", 0), Expected("gravity", 0, std::sin(th)), 1e-7);
  EXPECT_NEAR(At(f.obs, "gravity", 1), 0.0f, 1e-7);
  EXPECT_NEAR(At(f.obs, "gravity", 2), Expected("gravity", 2, -std::cos(th)), 1e-7);
}

// Every other entry for a constructed state with distinct numbers in every slot; no slot is left
// unwritten.
TEST(ObservationTest, EveryEntryEqualsItsQuantity) {
  Fixture f;
  f.in.command = Vec3(0.7, -0.2, 0.4);
  f.data.v.head<3>() << 0.5, -0.1, 0.05;
  f.data.v.segment<3>(3) << 0.2, -0.3, 0.9;
  for (int j = 0; j < 12; ++j) {
    f.data.q[7 + j] = f.model.q_stand[j] + 0.01 * (j + 1);
    f.data.v[6 + j] = 0.3 * (j - 6);
    f.data.q_target[j] = f.model.q_stand[j] - 0.02 * j;
    f.in.joint_pos_err_hist[0][j] = 0.001 * j;
    f.in.joint_pos_err_hist[1][j] = -0.002 * j;
    f.in.joint_vel_hist[0][j] = 0.5 * j;
    f.in.joint_vel_hist[1][j] = -0.25 * j;
    f.in.joint_target_hist[0][j] = f.model.q_stand[j] + 0.03 * j;
    f.in.joint_target_hist[1][j] = f.model.q_stand[j] - 0.04 * j;
  }
  f.in.ftg_phase = {0.1, 1.0, 2.0, 4.0};
  f.in.ftg_frequency = {1.0, 1.5, 2.0, 2.5};
  f.in.ftg_base_frequency = 1.25;
  f.Write();
  for (float x : f.obs) ASSERT_TRUE(std::isfinite(x));
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(At(f.obs, "command", i), Expected("command", i, f.in.command[i]));
    EXPECT_EQ(At(f.obs, "base_lin_vel", i), Expected("base_lin_vel", i, f.data.v[i]));
    EXPECT_EQ(At(f.obs, "base_ang_vel", i), Expected("base_ang_vel", i, f.data.v[3 + i]));
  }
  for (int j = 0; j < 12; ++j) {
    EXPECT_NEAR(At(f.obs, "joint_pos", j), Expected("joint_pos", j, 0.01 * (j + 1)), 1e-6);
    EXPECT_EQ(At(f.obs, "joint_vel", j), Expected("joint_vel", j, 0.3 * (j - 6)));
    EXPECT_NEAR(At(f.obs, "joint_pos_err", j),
                Expected("joint_pos_err", j, -0.02 * j - 0.01 * (j + 1)), 1e-6);
    EXPECT_EQ(At(f.obs, "joint_pos_err_hist", j), Expected("joint_pos_err_hist", j, 0.001 * j));
    EXPECT_EQ(At(f.obs, "joint_pos_err_hist", 12 + j),
              Expected("joint_pos_err_hist", 12 + j, -0.002 * j));
    EXPECT_EQ(At(f.obs, "joint_vel_hist", j), Expected("joint_vel_hist", j, 0.5 * j));
    EXPECT_EQ(At(f.obs, "joint_vel_hist", 12 + j), Expected("joint_vel_hist", 12 + j, -0.25 * j));
    EXPECT_NEAR(At(f.obs, "joint_target_hist", j), Expected("joint_target_hist", j, 0.03 * j),
                1e-6);
    EXPECT_NEAR(At(f.obs, "joint_target_hist", 12 + j),
                Expected("joint_target_hist", 12 + j, -0.04 * j), 1e-6);
  }
  for (int l = 0; l < 4; ++l) {
    EXPECT_EQ(At(f.obs, "ftg_frequency", l), Expected("ftg_frequency", l, f.in.ftg_frequency[l]));
    EXPECT_NEAR(At(f.obs, "ftg_phase", l), std::sin(f.in.ftg_phase[l]), 1e-7);
    EXPECT_NEAR(At(f.obs, "ftg_phase", 4 + l), std::cos(f.in.ftg_phase[l]), 1e-7);
  }
  EXPECT_EQ(At(f.obs, "ftg_base_frequency", 0), Expected("ftg_base_frequency", 0, 1.25));
}

// Privileged entries: frictions, contacts, forces rotated into B (base yawed by 90 degrees, so
// a force along +x_W is along -y_B), the push wrench, design and mass ratios.
TEST(ObservationTest, PrivilegedEntriesEqualTheirQuantities) {
  const engine::Model nominal = robots::AnymalC();
  engine::Model model = nominal;
  model.inertia[0].mass *= 1.05;
  model.inertia[5].mass *= 0.92;
  engine::Data data(model);
  data.q = engine::NeutralConfiguration();
  const double half = std::acos(-1.0) / 4;  // 90 degrees about z
  data.q.segment<4>(3) << std::cos(half), 0.0, 0.0, std::sin(half);
  data.foot_friction = {0.6, 0.9, 1.3, 1.9};
  data.foot_contact = {true, false, true, false};
  for (int l = 0; l < 4; ++l) data.foot_force_W[l] = Vec3(10.0 * (l + 1), 0.0, 100.0);
  data.external_force_W = Vec3(30.0, 0.0, 0.0);
  data.external_torque_W = Vec3(0.0, 20.0, 5.0);
  std::array<robots::CamDesign, 4> designs;
  for (int l = 0; l < 4; ++l) designs[l] = {0.3 + 0.01 * l, 0.08, 0.06, 0.1};
  std::array<float, kPrivilegedDim> p;
  p.fill(std::numeric_limits<float>::quiet_NaN());
  WritePrivileged(model, nominal, data, designs, p.data());
  for (float x : p) ASSERT_TRUE(std::isfinite(x));
  for (int l = 0; l < 4; ++l) {
    EXPECT_EQ(AtP(p, "foot_friction", l),
              Expected("foot_friction", l, data.foot_friction[l], true));
    EXPECT_EQ(AtP(p, "foot_contact", l), l % 2 == 0 ? 1.0f : 0.0f);
    EXPECT_NEAR(AtP(p, "foot_force", 3 * l + 0), 0.0f, 1e-5);
    EXPECT_NEAR(AtP(p, "foot_force", 3 * l + 1), Expected("foot_force", 1, -10.0 * (l + 1), true),
                1e-5);
    EXPECT_NEAR(AtP(p, "foot_force", 3 * l + 2), Expected("foot_force", 2, 100.0, true), 1e-5);
    EXPECT_NEAR(AtP(p, "design", l), 0.3 + 0.01 * l, 1e-7);
  }
  EXPECT_NEAR(AtP(p, "external_wrench", 1), Expected("external_wrench", 1, -30.0, true), 1e-5);
  EXPECT_NEAR(AtP(p, "external_wrench", 3), Expected("external_wrench", 3, 20.0, true), 1e-5);
  EXPECT_NEAR(AtP(p, "external_wrench", 5), Expected("external_wrench", 5, 5.0, true), 1e-5);
  EXPECT_NEAR(AtP(p, "design", 4), 0.08f, 1e-7);
  EXPECT_NEAR(AtP(p, "design", 5), 0.06f, 1e-7);
  EXPECT_NEAR(AtP(p, "design", 6), 0.1f, 1e-7);
  EXPECT_NEAR(AtP(p, "link_mass", 0), Expected("link_mass", 0, 1.05, true), 1e-5);
  EXPECT_NEAR(AtP(p, "link_mass", 5), Expected("link_mass", 5, 0.92, true), 1e-5);
  EXPECT_NEAR(AtP(p, "link_mass", 1), 0.0f, 1e-6);
}

// The scan against independent arithmetic: a tilted plane h = 0.2 x - 0.1 y + 0.05 (exact under
// bilinear interpolation) and a base yawed by 30 degrees and pitched by 0.3 rad (the heading must
// ignore pitch), each point rotated here with an Eigen quaternion of the yaw alone.
TEST(ObservationTest, HeightScanReadsTheTerrainInTheHeadingFrame) {
  const int n = 61;
  const double cell = 0.1;
  const Eigen::Vector2d origin(-2.0, -1.0);
  std::vector<double> h(n * n);
  const auto plane = [](double x, double y) { return 0.2 * x - 0.1 * y + 0.05; };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) h[j * n + i] = plane(origin.x() + cell * i, origin.y() + cell * j);
  }
  const terrains::Heightfield terrain(n, n, cell, origin, h, terrains::Interpolation::kSmooth);
  const double yaw = 30.0 * std::numbers::pi / 180.0;
  const Eigen::Quaterniond q_yaw(Eigen::AngleAxisd(yaw, Vec3::UnitZ()));
  const Eigen::Quaterniond q_WB = q_yaw * Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Vec3::UnitY()));
  engine::Data data{robots::AnymalC()};
  data.q = engine::NeutralConfiguration();
  data.q.head<3>() = Vec3(1.0, 2.0, 0.9);
  data.q.segment<4>(3) << q_WB.w(), q_WB.x(), q_WB.y(), q_WB.z();
  std::array<float, PrivilegedDim(true)> p;
  p.fill(std::numeric_limits<float>::quiet_NaN());
  WriteHeightScan(terrain, data, p.data());
  for (int k = 0; k < kPrivilegedDim; ++k) EXPECT_TRUE(std::isnan(p[k])) << "wrote entry " << k;
  for (int i = 0; i < kHeightScanNx; ++i) {
    for (int j = 0; j < kHeightScanNy; ++j) {
      const Vec3 p_W = data.q.head<3>() + q_yaw * Vec3(-0.5 + 0.1 * i, -0.4 + 0.1 * j, 0.0);
      const double depth = 0.9 - plane(p_W.x(), p_W.y());
      EXPECT_NEAR(p[kPrivilegedDim + i * kHeightScanNy + j], depth - 0.5, 1e-6)
          << "point " << i << ", " << j;
    }
  }
}

// A pit 1 m deep ahead of the base and a wall 1 m above it behind: the readings clamp to the
// documented range, and the flat part reads the base height exactly.
TEST(ObservationTest, HeightScanClampsPitsAndWalls) {
  const int n = 41;
  std::vector<double> h(n * n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      // Vertices half a cell off the scan points, so every point is well inside a cell.
      const double x = -2.05 + 0.1 * i;
      h[j * n + i] = x > 0.4 ? -1.0 : (x < -0.3 ? 1.6 : 0.0);
    }
  }
  const terrains::Heightfield terrain(n, n, 0.1, Eigen::Vector2d(-2.05, -2.05), h,
                                      terrains::Interpolation::kBlocky);
  engine::Data data{robots::AnymalC()};
  data.q = engine::NeutralConfiguration();
  data.q[2] = 0.55;
  std::array<float, PrivilegedDim(true)> p;
  WriteHeightScan(terrain, data, p.data());
  for (int i = 0; i < kHeightScanNx; ++i) {
    const double x = -0.5 + 0.1 * i;
    const double expected = x > 0.45 ? kHeightScanMax : (x < -0.25 ? kHeightScanMin : 0.55);
    for (int j = 0; j < kHeightScanNy; ++j) {
      EXPECT_NEAR(p[kPrivilegedDim + i * kHeightScanNy + j], expected - 0.5, 1e-6) << "x " << x;
    }
  }
}

}  // namespace
}  // namespace springbok::env
