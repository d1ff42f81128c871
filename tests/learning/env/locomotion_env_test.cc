#include "learning/env/locomotion_env.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string_view>

#include "engine/kinematics.h"
#include "tests/support/alloc_counter.h"

namespace springbok::env {
namespace {

nn::Matrix RandomActions(int n, std::mt19937_64* gen, double scale = 1.0) {
  std::normal_distribution<float> g(0.0f, static_cast<float>(scale));
  nn::Matrix a(n, kActionDim);
  for (int i = 0; i < a.size(); ++i) a.data()[i] = g(*gen);
  return a;
}

bool SameOutput(const ppo::VecEnvOutput& a, const ppo::VecEnvOutput& b) {
  if (a.obs != b.obs || a.privileged != b.privileged || a.rewards != b.rewards) return false;
  if (a.dones != b.dones || a.time_outs != b.time_outs) return false;
  if (a.episodes.size() != b.episodes.size()) return false;
  for (std::size_t i = 0; i < a.episodes.size(); ++i) {
    if (a.episodes[i].env != b.episodes[i].env) return false;
    for (std::size_t k = 0; k < a.episodes[i].metrics.size(); ++k) {
      const double x = a.episodes[i].metrics[k], y = b.episodes[i].metrics[k];
      if (!(x == y || (std::isnan(x) && std::isnan(y)))) return false;
    }
  }
  return true;
}

EnvConfig SmallRough(int num_envs, int threads) {
  EnvConfig c = TaskConfig("rough");
  c.num_envs = num_envs;
  c.threads = threads;
  c.curriculum.num_rows = 2;
  c.curriculum.max_init_row = 1;
  c.curriculum.tile_size = 4.0;
  c.termination.episode_length_s = 1.0;  // several auto-resets within the test
  c.randomization.push_interval = {0.2, 0.5};
  c.randomization.qbar_jitter = 0.05;
  return c;
}

TEST(LocomotionEnvTest, SpecAndResetShapes) {
  EnvConfig c = TaskConfig("flat");
  c.num_envs = 3;
  LocomotionEnv env(c);
  EXPECT_EQ(env.spec().num_envs, 3);
  EXPECT_EQ(env.spec().obs_dim, 133);
  EXPECT_EQ(env.spec().privileged_dim, 46);
  EXPECT_EQ(env.spec().action_dim, 16);
  EXPECT_EQ(env.spec().metric_names.size(), static_cast<std::size_t>(kNumMetrics));
  ppo::VecEnvOutput out;
  env.Reset(7, &out);
  EXPECT_EQ(out.obs.rows(), 3);
  EXPECT_TRUE(out.obs.allFinite());
  EXPECT_TRUE(out.privileged.allFinite());
  nn::Matrix bad(3, 12);
  EXPECT_THROW(env.Step(bad, &out), std::invalid_argument);
}

// Check 5a: the same seed and actions give the same bits with 1 and 2 threads, on rough terrain
// with every randomisation on and several auto-resets.
TEST(LocomotionEnvTest, DeterministicAcrossThreadCounts) {
  ppo::VecEnvOutput out1, out2;
  LocomotionEnv env1(SmallRough(6, 1));
  LocomotionEnv env2(SmallRough(6, 2));
  env1.Reset(42, &out1);
  env2.Reset(42, &out2);
  ASSERT_TRUE(SameOutput(out1, out2));
  std::mt19937_64 gen(3);
  int ended = 0;
  for (int t = 0; t < 150; ++t) {
    const nn::Matrix a = RandomActions(6, &gen);
    env1.Step(a, &out1);
    env2.Step(a, &out2);
    ASSERT_TRUE(SameOutput(out1, out2)) << "step " << t;
    ended += static_cast<int>(out1.episodes.size());
  }
  EXPECT_GE(ended, 6);  // auto-resets happened
  std::printf("determinism: 150 steps x 6 envs, %d episodes ended, 1 vs 2 threads identical\n",
              ended);
}

// Instances built at different heap positions give the same bits (the engine's last bits depend
// on the alignment of Data; LocomotionEnv pins it).
TEST(LocomotionEnvTest, DeterministicAcrossInstances) {
  std::vector<std::unique_ptr<LocomotionEnv>> envs;
  std::vector<std::unique_ptr<char[]>> pads;
  for (int k = 0; k < 4; ++k) {
    pads.push_back(std::make_unique<char[]>(8 + 24 * k));  // shifts later heap blocks
    envs.push_back(std::make_unique<LocomotionEnv>(SmallRough(3, 1)));
  }
  std::vector<ppo::VecEnvOutput> outs(envs.size());
  for (std::size_t k = 0; k < envs.size(); ++k) envs[k]->Reset(8, &outs[k]);
  std::mt19937_64 gen(10);
  for (int t = 0; t < 200; ++t) {
    const nn::Matrix a = RandomActions(3, &gen);
    for (std::size_t k = 0; k < envs.size(); ++k) envs[k]->Step(a, &outs[k]);
    for (std::size_t k = 1; k < envs.size(); ++k) {
      ASSERT_TRUE(SameOutput(outs[0], outs[k])) << "instance " << k << " step " << t;
    }
  }
}

// Check 5b: the episode after an auto-reset equals an explicit ResetEnvironment with the same
// stream (env, episode 1). Flat single-tile curriculum, so the tile is the same either way.
TEST(LocomotionEnvTest, AutoResetEqualsExplicitReset) {
  EnvConfig c = TaskConfig("flat");
  c.num_envs = 2;
  c.termination.episode_length_s = 0.4;  // 20 policy steps
  c.randomization.push_interval = {0.1, 0.3};
  c.randomization.qbar_jitter = 0.05;
  LocomotionEnv a(c), b(c);
  ppo::VecEnvOutput oa, ob;
  a.Reset(9, &oa);
  b.Reset(9, &ob);
  std::mt19937_64 gen(4);
  for (int t = 0; t < 20; ++t) a.Step(RandomActions(2, &gen), &oa);
  ASSERT_EQ(oa.dones[0], 1);
  ASSERT_EQ(oa.time_outs[0], 1);
  ASSERT_EQ(a.state(0).episode, 1u);
  // Explicit reset of both environments of b to episode 1.
  b.ResetEnvironment(0, 1);
  b.ResetEnvironment(1, 1);
  b.WriteObservations(&ob.obs, &ob.privileged);
  ASSERT_EQ(oa.obs, ob.obs);
  ASSERT_EQ(oa.privileged, ob.privileged);
  for (int t = 0; t < 30; ++t) {
    const nn::Matrix act = RandomActions(2, &gen);
    a.Step(act, &oa);
    b.Step(act, &ob);
    ASSERT_TRUE(SameOutput(oa, ob)) << "step " << t;
  }
}

// In the running env, the history entries hold the joint quantities of 2 and 4 physics steps
// ago (t - 0.01 s, t - 0.02 s at 5 ms), and the target history the last two targets. Checked with
// one physics step per policy step so that every physics state is visible from outside.
TEST(LocomotionEnvTest, HistoryEntriesHoldPastStates) {
  EnvConfig c = TaskConfig("flat");
  c.num_envs = 1;
  c.substeps = 1;
  LocomotionEnv env(c);
  ppo::VecEnvOutput out;
  env.Reset(21, &out);
  std::mt19937_64 gen(9);
  std::vector<engine::VecJ> qd, err, target;
  const LayoutEntry& vel_hist = FindEntry(kObservationLayout, "joint_vel_hist");
  const LayoutEntry& err_hist = FindEntry(kObservationLayout, "joint_pos_err_hist");
  const LayoutEntry& tgt_hist = FindEntry(kObservationLayout, "joint_target_hist");
  for (int t = 0; t < 30; ++t) {
    env.Step(RandomActions(1, &gen, 0.5), &out);
    const engine::Data& d = env.data(0);
    qd.push_back(d.v.tail<12>());
    err.push_back(d.q_target - d.q.tail<12>());
    target.push_back(d.q_target);
    if (t < 4) continue;
    for (int j = 0; j < 12; ++j) {
      EXPECT_EQ(out.obs(0, vel_hist.offset + j), vel_hist.scale * static_cast<float>(qd[t - 2][j]));
      EXPECT_EQ(out.obs(0, vel_hist.offset + 12 + j),
                vel_hist.scale * static_cast<float>(qd[t - 4][j]));
      EXPECT_EQ(out.obs(0, err_hist.offset + j), static_cast<float>(err[t - 2][j]));
      EXPECT_EQ(out.obs(0, err_hist.offset + 12 + j), static_cast<float>(err[t - 4][j]));
      EXPECT_EQ(out.obs(0, tgt_hist.offset + j),
                static_cast<float>(target[t][j] - env.nominal_model().q_stand[j]));
      EXPECT_EQ(out.obs(0, tgt_hist.offset + 12 + j),
                static_cast<float>(target[t - 1][j] - env.nominal_model().q_stand[j]));
    }
  }
}

// SaveState / LoadState resume bit for bit.
TEST(LocomotionEnvTest, SaveLoadResumesBitExact) {
  LocomotionEnv a(SmallRough(3, 1)), b(SmallRough(3, 1));
  ppo::VecEnvOutput oa, ob;
  a.Reset(5, &oa);
  b.Reset(77, &ob);
  std::mt19937_64 gen(5);
  for (int t = 0; t < 40; ++t) a.Step(RandomActions(3, &gen), &oa);
  std::string bytes;
  a.SaveState(&bytes);
  b.LoadState(bytes);
  for (int t = 0; t < 80; ++t) {
    const nn::Matrix act = RandomActions(3, &gen);
    a.Step(act, &oa);
    b.Step(act, &ob);
    ASSERT_TRUE(SameOutput(oa, ob)) << "step " << t;
  }
  EXPECT_THROW(b.LoadState(bytes.substr(0, bytes.size() - 3)), std::runtime_error);
  EXPECT_THROW(b.LoadState("garbage"), std::runtime_error);
}

// The same with termination off on rough ground, so that robots fall and their bodies (thighs,
// shanks, base) touch the terrain: the body-collision path must resume bit for bit too.
TEST(LocomotionEnvTest, SaveLoadResumesBitExactWithBodyContacts) {
  EnvConfig c = SmallRough(4, 1);
  c.termination.base_contact = false;
  c.termination.thigh_contact = false;
  c.termination.max_tilt = 3.2;
  c.termination.episode_length_s = 20.0;
  LocomotionEnv a(c), b(c);
  ppo::VecEnvOutput oa, ob;
  a.Reset(5, &oa);
  b.Reset(6, &ob);
  std::mt19937_64 gen(8);
  for (int t = 0; t < 100; ++t) a.Step(RandomActions(4, &gen, 2.0), &oa);
  int body_contacts = 0;
  for (int i = 0; i < 4; ++i) {
    for (int k = 0; k < a.data(i).contacts.count; ++k) {
      body_contacts += a.data(i).contacts.contacts[k].leg < 0 ? 1 : 0;
    }
  }
  std::string bytes;
  a.SaveState(&bytes);
  b.LoadState(bytes);
  for (int t = 0; t < 100; ++t) {
    const nn::Matrix act = RandomActions(4, &gen, 2.0);
    a.Step(act, &oa);
    b.Step(act, &ob);
    ASSERT_TRUE(SameOutput(oa, ob)) << "step " << t << ", body contacts at save " << body_contacts;
  }
  std::printf("save/load with %d body contacts at the save point: bit exact\n", body_contacts);
}

// No heap allocation in Step() after the first call, including steps where episodes end.
TEST(LocomotionEnvTest, StepDoesNotAllocate) {
  EnvConfig c = TaskConfig("flat");
  c.num_envs = 4;
  c.threads = 1;
  c.termination.episode_length_s = 0.2;
  LocomotionEnv env(c);
  ppo::VecEnvOutput out;
  env.Reset(1, &out);
  std::mt19937_64 gen(6);
  const nn::Matrix act = RandomActions(4, &gen, 0.3);
  for (int t = 0; t < 12; ++t) env.Step(act, &out);  // warm-up, with episode ends
  int ended = 0;
  testing::AllocationScope scope;
  for (int t = 0; t < 40; ++t) {
    env.Step(act, &out);
    ended += static_cast<int>(out.episodes.size());
  }
  EXPECT_EQ(scope.Count(), 0);
  EXPECT_GT(ended, 0);
}

// A diverged environment is reset and counted; the others and the outputs stay finite.
TEST(LocomotionEnvTest, DivergenceResetsAndIsCounted) {
  EnvConfig c = TaskConfig("flat");
  c.num_envs = 2;
  c.termination.max_joint_speed = 1e-3;  // any motion counts as runaway
  LocomotionEnv env(c);
  ppo::VecEnvOutput out;
  env.Reset(3, &out);
  std::mt19937_64 gen(7);
  env.Step(RandomActions(2, &gen, 2.0), &out);
  EXPECT_EQ(env.divergence_count(), 2);
  EXPECT_EQ(out.dones[0], 1);
  EXPECT_EQ(out.time_outs[0], 0);
  EXPECT_TRUE(out.obs.allFinite());
  ASSERT_EQ(out.episodes.size(), 2u);
  EXPECT_EQ(out.episodes[0].metrics[6], 1.0);  // diverged
}

// A NaN action is not propagated: it is clipped away or diverges and resets.
TEST(LocomotionEnvTest, NanActionDoesNotPoisonTheBatch) {
  EnvConfig c = TaskConfig("flat");
  c.num_envs = 2;
  LocomotionEnv env(c);
  ppo::VecEnvOutput out;
  env.Reset(3, &out);
  nn::Matrix act = nn::Matrix::Zero(2, kActionDim);
  act(0, 5) = std::numeric_limits<float>::quiet_NaN();
  for (int t = 0; t < 3; ++t) env.Step(act, &out);
  EXPECT_TRUE(out.obs.allFinite());
  EXPECT_TRUE(out.privileged.allFinite());
  EXPECT_TRUE(out.rewards.allFinite());
}

// Randomisation ranges are respected and the design is feasible.
TEST(LocomotionEnvTest, RandomisationWithinRanges) {
  EnvConfig c = TaskConfig("flat");
  c.num_envs = 16;
  c.randomization.qbar_jitter = 0.1;
  LocomotionEnv env(c);
  ppo::VecEnvOutput out;
  env.Reset(11, &out);
  const auto& z = c.randomization;
  double mass_min = 1e9, mass_max = 0;
  for (int i = 0; i < c.num_envs; ++i) {
    const EnvState& s = env.state(i);
    for (int l = 0; l < 4; ++l) {
      EXPECT_TRUE(robots::IsFeasibleCamDesign(c.cam, s.designs[l], c.design_bounds));
      EXPECT_GE(env.data(i).foot_friction[l], z.friction.lo);
      EXPECT_LE(env.data(i).foot_friction[l], z.friction.hi);
    }
    EXPECT_GE(s.command.x(), z.command_x.lo);
    EXPECT_LE(s.command.x(), z.command_x.hi);
    EXPECT_LE(std::abs(s.command.y()), z.command_y.hi);
    EXPECT_LE(std::abs(s.command.z()), z.command_yaw.hi);
    for (int b = 0; b < engine::kNumBodies; ++b) {
      const double r = env.model(i).inertia[b].mass / env.nominal_model().inertia[b].mass;
      mass_min = std::min(mass_min, r);
      mass_max = std::max(mass_max, r);
      EXPECT_NEAR(env.model(i).inertia[b].Com().norm(), env.nominal_model().inertia[b].Com().norm(),
                  1e-12);
    }
  }
  EXPECT_GE(mass_min, 0.9);
  EXPECT_LE(mass_max, 1.1);
  EXPECT_LT(mass_min, 0.93);
  EXPECT_GT(mass_max, 1.07);
  // Designs differ between environments (random mode).
  EXPECT_NE(env.state(0).designs[0].a, env.state(1).designs[0].a);
}

// randomization.spawn_offset spreads the start over the spawn platform, U[-s, s] in x and y
// about the tile centre (at 0, PushesCommandsAndTiles: exactly the centre), the same for the
// same seed; the platform test of the curriculum still measures from the centre.
TEST(LocomotionEnvTest, SpawnOffsetSpreadsTheStartOverThePlatform) {
  EnvConfig c = TaskConfig("rough");
  c.num_envs = 32;
  c.randomization.spawn_offset = 0.5;
  LocomotionEnv env(c), again(c);
  ppo::VecEnvOutput out, out_again;
  env.Reset(5, &out);
  again.Reset(5, &out_again);
  double largest = 0.0;
  for (int i = 0; i < c.num_envs; ++i) {
    const Eigen::Vector3d centre = env.curriculum().TileCentre(env.state(i).tile);
    EXPECT_EQ(env.state(i).spawn, centre);
    const Eigen::Vector2d offset(env.data(i).q[0] - centre.x(), env.data(i).q[1] - centre.y());
    EXPECT_LE(offset.cwiseAbs().maxCoeff(), 0.5) << i;
    largest = std::max(largest, offset.cwiseAbs().maxCoeff());
    EXPECT_EQ(env.data(i).q, again.data(i).q) << i;
  }
  EXPECT_GT(largest, 0.4) << "32 robots, two coordinates each, spread over +-0.5 m";
  EXPECT_NE(env.data(0).q[0], env.data(1).q[0]);
}

// Pushes come at random times within the configured magnitudes; commands are redrawn within
// the episode; each robot spawns at the centre of its curriculum tile.
TEST(LocomotionEnvTest, PushesCommandsAndTiles) {
  EnvConfig c = TaskConfig("rough");
  c.num_envs = 8;
  c.curriculum.tile_size = 4.0;
  c.curriculum.num_rows = 3;
  c.curriculum.max_init_row = 2;
  c.randomization.push_interval = {0.1, 0.3};
  c.randomization.push_duration = 0.04;
  c.randomization.command_resample_s = 0.2;
  LocomotionEnv env(c);
  ppo::VecEnvOutput out;
  env.Reset(13, &out);
  for (int i = 0; i < c.num_envs; ++i) {
    const Eigen::Vector3d centre = env.curriculum().TileCentre(env.state(i).tile);
    EXPECT_NEAR(env.data(i).q[0], centre.x(), 1e-12);
    EXPECT_NEAR(env.data(i).q[1], centre.y(), 1e-12);
    EXPECT_EQ(env.state(i).tile, env.curriculum().InitialTile(i));
  }
  const nn::Matrix zero = nn::Matrix::Zero(c.num_envs, kActionDim);
  const Eigen::Vector3d first_command = env.state(0).command;
  int pushed_steps = 0, quiet_steps = 0;
  double max_force = 0.0, max_torque = 0.0;
  for (int t = 0; t < 30; ++t) {
    env.Step(zero, &out);
    const engine::Data& d = env.data(0);
    if (out.dones[0]) break;
    if (d.external_force_W.norm() > 0.0) {
      ++pushed_steps;
    } else {
      ++quiet_steps;
    }
    max_force = std::max(max_force, d.external_force_W.norm());
    max_torque = std::max(max_torque, d.external_torque_W.norm());
  }
  EXPECT_GT(pushed_steps, 0);
  EXPECT_GT(quiet_steps, 0);
  EXPECT_LE(max_force, 50.0);
  EXPECT_LE(max_torque, 50.0);
  EXPECT_NE(env.state(0).command, first_command);
  // The privileged observation shows the push wrench while it acts (in B, scaled).
  const LayoutEntry& w = FindEntry(kPrivilegedLayout, "external_wrench");
  const Eigen::Vector3d f_B =
      engine::BaseRotation(env.data(0).q).transpose() * env.data(0).external_force_W;
  EXPECT_NEAR(out.privileged(0, w.offset), w.scale * f_B.x(), 1e-4);
}

// The stairs and rough presets give the teacher the height scan; each row's scan is of its own
// robot: the point under the base (x 0, y 0 of the grid) reads z_B - h(x_B, y_B). Flat does not.
TEST(LocomotionEnvTest, TerrainPresetsAppendTheHeightScan) {
  EXPECT_FALSE(TaskConfig("flat").observation.height_scan);
  EXPECT_TRUE(TaskConfig("stairs").observation.height_scan);
  EnvConfig c = SmallRough(6, 1);
  LocomotionEnv env(c);
  ASSERT_EQ(env.spec().privileged_dim, 181);
  ppo::VecEnvOutput out;
  env.Reset(5, &out);
  ASSERT_EQ(out.privileged.cols(), 181);
  std::mt19937_64 gen(8);
  const int centre = kPrivilegedDim + 5 * kHeightScanNy + 4;  // x_5 = 0, y_4 = 0
  for (int t = 0; t < 25; ++t) {
    env.Step(RandomActions(c.num_envs, &gen, 0.5), &out);
    for (int i = 0; i < c.num_envs; ++i) {
      const engine::Vec3 p = env.data(i).q.head<3>();
      const double depth = std::clamp(p.z() - env.curriculum().world().Height(p.x(), p.y()),
                                      kHeightScanMin, kHeightScanMax);
      ASSERT_NEAR(out.privileged(i, centre), depth - 0.5, 1e-6) << "env " << i << " step " << t;
    }
  }
}

// Each ended episode reports the curriculum row of the tile it was played on.
TEST(LocomotionEnvTest, EpisodesReportTheirTerrainRow) {
  static_assert(std::string_view(kMetricNames[kTerrainRowMetric]) == "terrain_row");
  EnvConfig c = SmallRough(8, 1);
  c.curriculum.num_rows = 4;
  c.curriculum.max_init_row = 3;
  LocomotionEnv env(c);
  ppo::VecEnvOutput out;
  env.Reset(5, &out);
  std::vector<int> rows(c.num_envs);
  for (int i = 0; i < c.num_envs; ++i) rows[i] = env.state(i).tile.row;
  std::mt19937_64 gen(3);
  int ended = 0;
  std::vector<bool> seen_row(c.curriculum.num_rows, false);
  for (int t = 0; t < 200 && ended < 12; ++t) {
    env.Step(RandomActions(c.num_envs, &gen), &out);
    for (const ppo::EpisodeInfo& e : out.episodes) {
      EXPECT_EQ(e.metrics[kTerrainRowMetric], rows[e.env]) << "env " << e.env;
      seen_row[rows[e.env]] = true;
      ++ended;
    }
    for (int i = 0; i < c.num_envs; ++i) rows[i] = env.state(i).tile.row;
  }
  EXPECT_GE(ended, 12);
  EXPECT_GE(std::count(seen_row.begin(), seen_row.end(), true), 2);
}

// The curriculum's inputs: the path walked off the spawn platform grows by exactly the step's
// horizontal displacement when the base ends the step outside the platform square and stays put
// on it; the whole path and the commanded path grow every step.
TEST(LocomotionEnvTest, TravelOffThePlatformIsAccumulated) {
  EnvConfig c = SmallRough(6, 1);
  c.curriculum.platform_size = 0.1;  // the base leaves it within a few random steps
  c.termination.episode_length_s = 5.0;
  LocomotionEnv env(c);
  ppo::VecEnvOutput out;
  env.Reset(9, &out);
  std::mt19937_64 gen(4);
  int off_steps = 0, on_steps = 0;
  for (int t = 0; t < 60; ++t) {
    std::vector<EnvState> before;
    std::vector<Eigen::Vector3d> p_before;
    for (int i = 0; i < c.num_envs; ++i) {
      before.push_back(env.state(i));
      p_before.push_back(env.data(i).q.head<3>());
    }
    env.Step(RandomActions(c.num_envs, &gen, 0.5), &out);
    for (int i = 0; i < c.num_envs; ++i) {
      if (out.dones[i]) continue;  // the state was reset
      const EnvState& s = env.state(i);
      const Eigen::Vector3d p = env.data(i).q.head<3>();
      const double step = (p - p_before[i]).head<2>().norm();
      const double half = 0.5 * c.curriculum.platform_size;
      const bool off =
          std::max(std::abs(p.x() - s.spawn.x()), std::abs(p.y() - s.spawn.y())) > half;
      EXPECT_NEAR(s.off_platform_distance - before[i].off_platform_distance, off ? step : 0.0,
                  1e-12);
      EXPECT_NEAR(s.metrics.distance - before[i].metrics.distance, step, 1e-12);
      EXPECT_NEAR(s.commanded_distance - before[i].commanded_distance,
                  before[i].command.head<2>().norm() * c.policy_dt(), 1e-12);
      EXPECT_LE(s.off_platform_distance, s.metrics.distance + 1e-12);
      (off ? off_steps : on_steps) += 1;
    }
  }
  EXPECT_GT(off_steps, 0);
  EXPECT_GT(on_steps, 0);
}

// The payload preset adds 20 kg to the base.
TEST(LocomotionEnvTest, PayloadPresetAddsMass) {
  EnvConfig c = TaskConfig("payload");
  c.num_envs = 1;
  c.randomization.link_mass = 0.0;
  LocomotionEnv env(c);
  ppo::VecEnvOutput out;
  env.Reset(1, &out);
  EXPECT_NEAR(env.model(0).TotalMass(), env.nominal_model().TotalMass() + 20.0, 1e-9);
}

// Check 4: zero actions (the FTG trotting in place through IK and PD) keep the robot standing and
// stepping for 20 s on flat ground in >= 95 % of 100 randomised episodes (design, friction,
// masses, pushes, commands all randomised as by default). "Stepping": every foot leaves the
// ground and lands again at least 10 times in the episode.
TEST(LocomotionEnvTest, ZeroActionTrotStandsAndSteps) {
  EnvConfig c = TaskConfig("flat");
  c.num_envs = 100;
  LocomotionEnv env(c);
  ppo::VecEnvOutput out;
  env.Reset(2024, &out);
  const nn::Matrix zero = nn::Matrix::Zero(c.num_envs, kActionDim);
  const int steps = static_cast<int>(std::lround(c.termination.episode_length_s / c.policy_dt()));
  std::vector<std::array<int, 4>> touchdowns(c.num_envs, {0, 0, 0, 0});
  std::vector<std::array<bool, 4>> was_contact(c.num_envs, {true, true, true, true});
  std::vector<int> fell(c.num_envs, 0), timed_out(c.num_envs, 0);
  std::vector<double> height_min(c.num_envs, 1e9);
  for (int t = 0; t < steps; ++t) {
    env.Step(zero, &out);
    for (int i = 0; i < c.num_envs; ++i) {
      if (fell[i] || timed_out[i]) continue;
      if (out.dones[i]) {
        (out.time_outs[i] ? timed_out[i] : fell[i]) = 1;
        continue;
      }
      height_min[i] = std::min(height_min[i], env.data(i).q[2]);
      for (int l = 0; l < 4; ++l) {
        const bool contact = env.data(i).foot_contact[l];
        if (contact && !was_contact[i][l]) ++touchdowns[i][l];
        was_contact[i][l] = contact;
      }
    }
  }
  int standing_and_stepping = 0, n_fell = 0, n_not_stepping = 0;
  for (int i = 0; i < c.num_envs; ++i) {
    int min_td = 1 << 30;
    for (int l = 0; l < 4; ++l) min_td = std::min(min_td, touchdowns[i][l]);
    if (fell[i])
      ++n_fell;
    else if (min_td < 10)
      ++n_not_stepping;
    if (timed_out[i] && min_td >= 10) ++standing_and_stepping;
  }
  double min_h = 1e9;
  for (double h : height_min) min_h = std::min(min_h, h);
  std::printf(
      "zero-action trot: %d/100 stood and stepped for 20 s (fell %d, not stepping %d), "
      "lowest base height %.3f m\n",
      standing_and_stepping, n_fell, n_not_stepping, min_h);
  EXPECT_GE(standing_and_stepping, 95);
}

}  // namespace
}  // namespace springbok::env
