#include "learning/env/config.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

namespace springbok::env {
namespace {

// Expects ParseEnvConfig(yaml) to throw a ConfigError whose message contains every `parts`.
void ExpectError(const std::string& yaml, std::initializer_list<std::string> parts) {
  try {
    ParseEnvConfig(yaml, "test.yaml");
    ADD_FAILURE() << "no error for: " << yaml;
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    for (const auto& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << msg << " / " << p;
  }
}

TEST(EnvConfigTest, DefaultsArePaperNumbers) {
  const EnvConfig c;
  EXPECT_DOUBLE_EQ(c.policy_dt(), 0.02);  // 50 Hz over 4 x 5 ms
  EXPECT_EQ(c.randomization.friction.lo, 0.5);
  EXPECT_EQ(c.randomization.friction.hi, 2.0);
  EXPECT_EQ(c.randomization.push_force, 50.0);
  EXPECT_EQ(c.randomization.push_torque, 50.0);
  EXPECT_EQ(c.randomization.command_x.hi, 1.2);
  EXPECT_EQ(c.randomization.command_y.lo, -0.6);
  EXPECT_EQ(c.randomization.command_yaw.hi, 1.2);
  EXPECT_EQ(c.randomization.link_mass, 0.1);
  EXPECT_NO_THROW(ValidateEnvConfig(c));
}

TEST(EnvConfigTest, PresetsByName) {
  for (const auto& name : TaskNames()) {
    const EnvConfig c = TaskConfig(name);
    EXPECT_EQ(c.task, name);
    EXPECT_NO_THROW(ValidateEnvConfig(c)) << name;
  }
  EXPECT_EQ(TaskConfig("payload").randomization.payload_mass, 20.0);
  EXPECT_EQ(TaskConfig("standing").randomization.command_x.hi, 0.0);
  const auto rough = TaskConfig("rough").curriculum.columns;
  ASSERT_EQ(rough.size(), 3u);
  EXPECT_EQ(rough[0], terrains::TerrainType::kSteppingStones);
  EXPECT_EQ(TaskConfig("stairs").curriculum.columns[0], terrains::TerrainType::kStairsUp);
  EXPECT_THROW(TaskConfig("swimming"), ConfigError);
}

TEST(EnvConfigTest, YamlOverridesNestedAndDotted) {
  const EnvConfig c = ParseEnvConfig(
      "task: rough\n"
      "num_envs: 64\n"
      "rewards:\n  torque: -2.0e-5\n"
      "randomization.friction: [0.3, 1.5]\n"
      "curriculum: {columns: [flat, hills], num_rows: 3}\n",
      "inline");
  EXPECT_EQ(c.task, "rough");
  EXPECT_EQ(c.num_envs, 64);
  EXPECT_EQ(c.rewards.torque, -2.0e-5);
  EXPECT_EQ(c.randomization.friction.lo, 0.3);
  EXPECT_EQ(c.curriculum.columns.size(), 2u);
  EXPECT_EQ(c.curriculum.num_rows, 3);
  // Untouched keys keep the preset's values.
  EXPECT_EQ(c.rewards.tracking_lin_vel, RewardConfig{}.tracking_lin_vel);
}

TEST(EnvConfigTest, RoundTripThroughYaml) {
  EnvConfig c = TaskConfig("stairs");
  c.rewards.foot_slip = -0.37;
  c.randomization.command_y = {-0.1, 0.2};
  const EnvConfig d = ParseEnvConfig(ToYaml(c), "roundtrip");
  EXPECT_EQ(ToYaml(c), ToYaml(d));
}

TEST(EnvConfigTest, FieldTableDocumentsDefaults) {
  const auto table = ConfigFieldTable();
  EXPECT_GT(table.size(), 50u);
  bool found = false;
  for (const auto& f : table) {
    EXPECT_FALSE(f.doc.empty()) << f.key;
    if (f.key == "randomization.friction") {
      found = true;
      EXPECT_EQ(f.default_value, "[0.5, 2]");
    }
  }
  EXPECT_TRUE(found);
}

// Check 6: negative ranges, unknown task, out-of-space design, wrong types, unknown keys.
TEST(EnvConfigTest, BadValuesGiveClearErrors) {
  ExpectError("randomization:\n  friction: [2.0, 0.5]\n",
              {"test.yaml", "randomization.friction", "[2, 0.5]", "lo > hi"});
  ExpectError("randomization.friction: [-1.0, 0.5]\n",
              {"test.yaml", "randomization.friction", "negative"});
  ExpectError("randomization.push_force: -5\n", {"randomization.push_force", "-5"});
  ExpectError("task: swimming\n", {"test.yaml", "task", "swimming", "standing"});
  ExpectError(
      "randomization:\n  design_mode: fixed\n  fixed_design: {q_bar: 0.3, a: 0.5, b: 0.05}\n",
      {"test.yaml", "randomization.fixed_design", "0.5", "design space"});
  ExpectError("rewards.torqe: 1.0\n", {"test.yaml", "rewards.torqe", "unknown key"});
  ExpectError("num_envs: many\n", {"num_envs", "many", "integer"});
  ExpectError("physics_dt: 0\n", {"physics_dt", "> 0"});
  ExpectError("history.delay_1: 0.0123\n", {"history.delay_1", "0.0123"});
  ExpectError("curriculum.columns: [flat, lava]\n", {"curriculum.columns", "lava"});
  ExpectError("randomization.design_mode: sometimes\n", {"design_mode", "sometimes"});
  ExpectError("[1, 2, 3]\n", {"test.yaml", "mapping"});
  // Non-finite numbers, and bounds that keep a run within memory and the engine's range.
  ExpectError("rewards.torque: .nan\n", {"test.yaml", "rewards.torque", "finite"});
  ExpectError("randomization.push_force: .inf\n", {"randomization.push_force", "finite"});
  ExpectError("physics_dt: 10\n", {"physics_dt", "at most 0.05"});
  ExpectError("termination.episode_length_s: 1.0e10\n",
              {"termination.episode_length_s", "at most 3600"});
  ExpectError("num_envs: 100000000\n", {"num_envs", "100000000"});
  ExpectError("threads: 70000\n", {"threads", "70000"});
  ExpectError("randomization.spawn_offset: -0.1\n", {"randomization.spawn_offset", "-0.1"});
  ExpectError("randomization.spawn_offset: 1.5\n", {"test.yaml", "randomization.spawn_offset",
                                                    "1.5", "half of curriculum.platform_size"});
}

// YAML parsers keep one of two equal keys (yaml-cpp iterates both, a rebuilt mapping keeps the
// last): a key given twice, in one mapping or dotted and nested, and a second document are
// errors rather than silently dropped.
TEST(EnvConfigTest, KeysGivenTwiceAndSecondDocumentsAreErrors) {
  ExpectError("rewards.torque: -1.0e-5\nrewards.torque: -2.0e-5\n",
              {"test.yaml", "rewards.torque", "given twice"});
  ExpectError("rewards: {torque: -1.0e-5}\nrewards.torque: -2.0e-5\n",
              {"rewards.torque", "dotted and nested"});
  ExpectError("rewards: {torque: -1.0e-5}\nnum_envs: 8\nrewards: {sigma_lin: 0.3}\n",
              {"rewards", "given twice"});
  ExpectError("num_envs: 8\n---\nnum_envs: 16\n", {"test.yaml", "2 YAML documents"});
  EXPECT_EQ(ParseEnvConfig("num_envs: 8\n---\n# nothing\n", "ok.yaml").num_envs, 8);
  // Aliases of mappings of aliases: a few hundred bytes that expand to 10^10 keys.
  std::string laughs = "l0: &l0 {a: 1, b: 1, c: 1, d: 1, e: 1, f: 1, g: 1, h: 1, i: 1, j: 1}\n";
  for (int k = 1; k < 10; ++k) {
    const std::string p = "*l" + std::to_string(k - 1);
    laughs += "l" + std::to_string(k) + ": &l" + std::to_string(k) + " {a: " + p + ", b: " + p +
              ", c: " + p + ", d: " + p + ", e: " + p + ", f: " + p + ", g: " + p + ", h: " + p +
              ", i: " + p + ", j: " + p + "}\n";
  }
  ExpectError(laughs, {"test.yaml", "more than 10000 keys"});
  EXPECT_EQ(ParseEnvConfig("rewards: {torque: -1.0e-5}\nrewards.sigma_lin: 0.3\n", "ok.yaml")
                .rewards.sigma_lin,
            0.3);
}

TEST(EnvConfigTest, LoadFileNamesTheFile) {
  const std::string path = ::testing::TempDir() + "env_config_test.yaml";
  {
    std::ofstream f(path);
    f << "task: payload\nrandomization: {command_x: [1.0, -1.0]}\n";
  }
  try {
    LoadEnvConfig(path);
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("randomization.command_x"), std::string::npos);
  }
  {
    std::ofstream f(path);
    f << "task: payload\nfixed_time: 1\n";
  }
  EXPECT_THROW(LoadEnvConfig(path), ConfigError);
  {
    std::ofstream f(path);
    f << "task: payload\nthreads: 2\n";
  }
  EXPECT_EQ(LoadEnvConfig(path).randomization.payload_mass, 20.0);
  std::remove(path.c_str());
  EXPECT_THROW(LoadEnvConfig("/nonexistent/env.yaml"), ConfigError);
}

}  // namespace
}  // namespace springbok::env
