// The `springbok optimize` command path: a tiny shell black box optimised end to end, its trace,
// resuming from the state file, and the error of a failing program.
#include "tools/optimize_command.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace springbok::tools {
namespace {

// Parses a command line (after the program name) as `springbok optimize ...` would.
OptimizeConfig Parse(std::vector<std::string> args) {
  CLI::App app{"test"};
  CLI::App* cmd = AddOptimizeCommand(app);
  args.insert(args.begin(), {"springbok", "optimize"});
  std::vector<const char*> argv;
  for (const std::string& a : args) argv.push_back(a.c_str());
  app.parse(static_cast<int>(argv.size()), argv.data());
  return ReadOptimizeConfig(*cmd);
}

std::vector<std::string> Lines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

class OptimizeCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / "springbok_optimize_test";
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  std::filesystem::path dir_;
};

// (x1 - 0.3)^2 + (x2 + 0.2)^2 computed by awk from the design on its command line.
const char* kBowl = "awk 'BEGIN { print (ARGV[1] - 0.3)^2 + (ARGV[2] + 0.2)^2 }'";

TEST_F(OptimizeCommandTest, OptimisesAShellBlackBoxAndResumesIdentically) {
  const std::vector<std::string> common = {"--objective-cmd", kBowl,    "--bounds",
                                           "-1:1,-1:1",       "--seed", "4"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = common;
    args.insert(args.end(), extra.begin(), extra.end());
    return Parse(args);
  };
  // Uninterrupted: 16 evaluations.
  ASSERT_EQ(RunOptimize(with({"--evaluations", "16", "--out", Path("full.csv")})), 0);
  const std::vector<std::string> full = Lines(Path("full.csv"));
  ASSERT_EQ(full.size(), 17u);
  EXPECT_EQ(full[0], "evaluation,x1,x2,value,std,feasible,best_value");
  // The best value of the last row is close to the bowl's minimum 0.
  const double best = std::stod(full.back().substr(full.back().rfind(',') + 1));
  EXPECT_LT(best, 1e-2);

  // Interrupted after 9 evaluations, then resumed from the state file up to 16.
  const std::string state = Path("run.state");
  ASSERT_EQ(RunOptimize(with({"--evaluations", "9", "--out", Path("part.csv"), "--state", state})),
            0);
  ASSERT_EQ(Lines(Path("part.csv")).size(), 10u);
  ASSERT_EQ(RunOptimize(with({"--evaluations", "16", "--out", Path("part.csv"), "--state", state})),
            0);
  EXPECT_EQ(Lines(Path("part.csv")), full);
  EXPECT_FALSE(std::filesystem::exists(state + ".tmp"));
}

TEST_F(OptimizeCommandTest, BuiltInFunctionWritesItsTrace) {
  ASSERT_EQ(RunOptimize(Parse(
                {"--function", "branin_disk", "--evaluations", "8", "--out", Path("trace.csv")})),
            0);
  const std::vector<std::string> lines = Lines(Path("trace.csv"));
  ASSERT_EQ(lines.size(), 9u);
  for (std::size_t i = 1; i < lines.size(); ++i) {
    EXPECT_NE(lines[i].find(",1,"), std::string::npos) << "infeasible row " << lines[i];
  }
}

TEST_F(OptimizeCommandTest, FailingProgramIsAnErrorNamingItAndItsOutput) {
  const OptimizeConfig c = Parse({"--objective-cmd", "sh -c 'echo segfault in solver; exit 2' sh",
                                  "--bounds", "0:1", "--evaluations", "3", "--out", Path("t.csv")});
  try {
    RunOptimize(c);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("exit 2"), std::string::npos) << what;
    EXPECT_NE(what.find("segfault in solver"), std::string::npos) << what;
    EXPECT_NE(what.find("status 2"), std::string::npos) << what;
  }
}

TEST_F(OptimizeCommandTest, BadBoundsAndMissingBoundsAreRejected) {
  EXPECT_THROW(Parse({"--objective-cmd", "true"}), CLI::ParseError);
  for (const char* bad : {"1:0", "0:1,x:2", "0:1,", "3"}) {
    try {
      RunOptimize(Parse({"--objective-cmd", "true", "--bounds", bad, "--out", Path("t.csv")}));
      FAIL() << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("--bounds"), std::string::npos) << e.what();
    }
  }
}

// One path for the trace and the state would have the state overwrite the trace; a negative
// seed would wrap around to a huge one.
TEST_F(OptimizeCommandTest, StateOverTheTraceAndNegativeSeedsAreRejected) {
  EXPECT_THROW(Parse({"--function", "branin", "--out", Path("t.csv"), "--state", Path("t.csv")}),
               std::invalid_argument);
  EXPECT_THROW(Parse({"--function", "branin", "--seed", "-3"}), CLI::ParseError);
}

}  // namespace
}  // namespace springbok::tools
