// The policy file (learning/ppo/policy_file.h): round trip, reading the policy out of a runner
// checkpoint, and clear errors for missing, corrupt and foreign files.
#include "learning/ppo/policy_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include "learning/ppo/checkpoint.h"
#include "learning/ppo/runner.h"
#include "tests/learning/double_integrator.h"

namespace springbok::ppo {
namespace {

// Not the defaults, so that the round trip has to carry them.
ActorCriticConfig SmallConfig() {
  ActorCriticConfig c = testing::SmallDoubleIntegratorPolicy();
  c.activation = nn::Activation::kTanh;
  c.init_noise_std = 0.5f;
  return c;
}

std::string TempDir(const std::string& name) {
  return testing::FreshTempDir("springbok_policy_file_test", name);
}

nn::Matrix RandomBatch(int rows, int cols, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n;
  nn::Matrix m(rows, cols);
  for (int i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
  return m;
}

TEST(PolicyFileTest, RoundTripGivesTheSameActions) {
  ActorCritic ac = MakeActorCritic(SmallConfig(), 3);
  ac.obs_normalizer.Update(RandomBatch(50, 2, 1));
  ac.privileged_normalizer.Update(RandomBatch(50, 2, 2));
  const std::string path = TempDir("round_trip") + "/policy.bin";
  SavePolicy(ac, path, "task: flat\n");
  const LoadedPolicy loaded = LoadPolicy(path);
  EXPECT_EQ(loaded.metadata, "task: flat\n");
  EXPECT_EQ(loaded.iteration, -1);
  EXPECT_EQ(loaded.policy.config.actor_hidden, ac.config.actor_hidden);
  EXPECT_EQ(loaded.policy.config.activation, nn::Activation::kTanh);
  EXPECT_EQ(loaded.policy.config.init_noise_std, 0.5f);
  EXPECT_EQ(loaded.policy.theta, ac.theta);
  EXPECT_EQ(loaded.policy.obs_normalizer.mean, ac.obs_normalizer.mean);
  EXPECT_EQ(loaded.policy.privileged_normalizer.var, ac.privileged_normalizer.var);
  const nn::Matrix obs = RandomBatch(7, 2, 4), priv = RandomBatch(7, 2, 5);
  ActorCriticWorkspace w1, w2;
  const nn::Matrix a1 = DeterministicAction(ac, obs, priv, &w1);
  const nn::Matrix a2 = DeterministicAction(loaded.policy, obs, priv, &w2);
  EXPECT_EQ(a1, a2);
}

TEST(PolicyFileTest, ReadsThePolicyOutOfARunnerCheckpoint) {
  testing::DoubleIntegratorParams p;
  testing::DoubleIntegratorEnv env(16, p);
  RunnerConfig rc;
  rc.num_steps_per_env = 8;
  rc.print_progress = false;
  rc.log_dir = TempDir("runner");
  rc.policy_metadata = "meta";
  ActorCriticConfig c = SmallConfig();
  c.activation = nn::Activation::kElu;
  Runner runner(&env, c, PpoConfig{}, rc);
  runner.Learn(2);
  const LoadedPolicy from_ckpt = LoadPolicy(rc.log_dir + "/model_2.ckpt");
  EXPECT_EQ(from_ckpt.iteration, 2);
  EXPECT_EQ(from_ckpt.policy.theta, runner.policy().theta);
  EXPECT_EQ(from_ckpt.policy.obs_normalizer.mean, runner.policy().obs_normalizer.mean);
  ASSERT_TRUE(from_ckpt.optimizer.has_value());
  EXPECT_EQ(from_ckpt.optimizer->learning_rate, runner.learning_rate());
  EXPECT_EQ(from_ckpt.optimizer->adam.m, runner.adam().m);
  EXPECT_EQ(from_ckpt.optimizer->adam.v, runner.adam().v);
  EXPECT_EQ(from_ckpt.optimizer->adam.step, runner.adam().step);
  // The runner also wrote the policy alone, with its metadata (and no optimiser).
  const LoadedPolicy from_file = LoadPolicy(rc.log_dir + "/policy.bin");
  EXPECT_EQ(from_file.policy.theta, runner.policy().theta);
  EXPECT_EQ(from_file.metadata, "meta");
  EXPECT_FALSE(from_file.optimizer.has_value());
}

void ExpectLoadError(const std::string& path, const std::string& fragment) {
  try {
    LoadPolicy(path);
    ADD_FAILURE() << "no error for " << path;
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
  }
}

TEST(PolicyFileTest, BadFilesGiveErrorsNamingTheFile) {
  const std::string dir = TempDir("bad");
  ExpectLoadError(dir + "/missing.bin", "");
  const ActorCritic ac = MakeActorCritic(SmallConfig(), 1);
  const std::string good = dir + "/good.bin";
  SavePolicy(ac, good);
  std::string bytes;
  {
    std::ifstream in(good, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::string corrupt = dir + "/corrupt.bin";
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x5a;
  std::ofstream(corrupt, std::ios::binary) << flipped;
  ExpectLoadError(corrupt, "checksum");
  const std::string truncated = dir + "/truncated.bin";
  std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() - 100);
  ExpectLoadError(truncated, "");
  const std::string foreign = dir + "/foreign.bin";
  CheckpointWriter w;
  w.Bytes("something.else");
  WriteCheckpointFile(foreign, w.payload());
  ExpectLoadError(foreign, "not a policy");
}

// Files that pass the checksum but hold what no trained policy can: non-finite weights or
// normaliser statistics (they evaluated to NaN actions, and --init trained on them), and an
// architecture of 2^30-wide layers (it crashed in the allocation).
TEST(PolicyFileTest, NonFiniteValuesAndHugeArchitecturesAreRejected) {
  const std::string dir = TempDir("non_finite");
  ActorCritic ac = MakeActorCritic(SmallConfig(), 1);
  ActorCritic bad = ac;
  bad.theta[3] = std::numeric_limits<float>::quiet_NaN();
  SavePolicy(bad, dir + "/nan_theta.bin");
  ExpectLoadError(dir + "/nan_theta.bin", "'theta': parameter 3");
  bad = ac;
  bad.obs_normalizer.var[1] = -1.0;
  SavePolicy(bad, dir + "/negative_var.bin");
  ExpectLoadError(dir + "/negative_var.bin", "obs_normalizer.var[1] = -1");
  bad = ac;
  bad.privileged_normalizer.count = std::numeric_limits<double>::infinity();
  SavePolicy(bad, dir + "/inf_count.bin");
  ExpectLoadError(dir + "/inf_count.bin", "privileged_normalizer.count = inf");

  ActorCriticConfig huge = SmallConfig();
  huge.actor_hidden = {1 << 30, 1 << 30};
  CheckpointWriter w;
  w.Bytes("springbok.ppo.Policy");
  WriteArchitecture(huge, &w);
  w.F32(huge.init_noise_std);
  WriteCheckpointFile(dir + "/huge.bin", w.payload());
  ExpectLoadError(dir + "/huge.bin", "actor_hidden[0]");
  huge = SmallConfig();
  huge.actor_hidden = {60000, 60000};  // each width allowed, 3.6e9 parameters are not
  EXPECT_THROW(MakeActorCritic(huge, 1), std::invalid_argument);
}

// A runner checkpoint's optimiser fields, patched (checksum recomputed): a learning rate that is
// not finite and positive, a non-finite first moment, a negative second moment. LoadPolicy (what
// train --init reads) and Runner::LoadCheckpoint (--resume) refuse each, naming the field.
TEST(PolicyFileTest, CorruptOptimizerStateInACheckpointIsRejected) {
  const std::string dir = TempDir("bad_optimizer");
  testing::DoubleIntegratorEnv env(16, testing::DoubleIntegratorParams{});
  RunnerConfig rc;
  rc.num_steps_per_env = 8;
  rc.print_progress = false;
  rc.log_dir = dir + "/run";
  Runner runner(&env, SmallConfig(), PpoConfig{}, rc);
  runner.Learn(2);
  const std::string payload = ReadCheckpointFile(rc.log_dir + "/model_2.ckpt");
  const auto bytes_of = [](const auto& v) {
    return std::string(reinterpret_cast<const char*>(&v), sizeof v);
  };
  // Where a field's value starts: after its tag (checkpoint.cc: F32 4, Floats 6 and a u64 length).
  const float lr = runner.learning_rate();
  const std::size_t lr_at = payload.find(bytes_of(std::uint32_t{4}) + bytes_of(lr));
  ASSERT_NE(lr_at, std::string::npos);
  const std::string array_header =
      bytes_of(std::uint32_t{6}) + bytes_of(static_cast<std::int64_t>(runner.policy().num_params));
  const std::size_t theta_at = payload.find(array_header);
  const std::size_t m_at = payload.find(array_header, theta_at + 1);
  const std::size_t v_at = payload.find(array_header, m_at + 1);
  ASSERT_NE(v_at, std::string::npos);
  const auto patched = [&](const std::string& name, std::size_t at, float value) {
    std::string p = payload;
    p.replace(at, sizeof value, bytes_of(value));
    const std::string path = dir + "/" + name + ".ckpt";
    WriteCheckpointFile(path, p);
    return path;
  };
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::string bad_lr = patched("nan_lr", lr_at + 4, nan);
  const std::string zero_lr = patched("zero_lr", lr_at + 4, 0.0f);
  const std::string bad_m = patched("nan_m", m_at + array_header.size(), nan);
  const std::string bad_v = patched("negative_v", v_at + array_header.size(), -1.0f);
  ExpectLoadError(bad_lr, "'learning_rate' = nan");
  ExpectLoadError(zero_lr, "'learning_rate' = 0");
  ExpectLoadError(bad_m, "'adam.m': not finite");
  ExpectLoadError(bad_v, "'adam.v': not finite and non-negative");
  for (const std::string& path : {bad_lr, bad_m, bad_v}) {
    testing::DoubleIntegratorEnv env2(16, testing::DoubleIntegratorParams{});
    RunnerConfig quiet = rc;
    quiet.log_dir.clear();
    Runner other(&env2, SmallConfig(), PpoConfig{}, quiet);
    EXPECT_THROW(other.LoadCheckpoint(path), std::runtime_error) << path;
  }
}

}  // namespace
}  // namespace springbok::ppo
