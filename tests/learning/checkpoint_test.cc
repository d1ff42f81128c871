#include "learning/ppo/checkpoint.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace springbok::ppo {
namespace {

namespace fs = std::filesystem;

std::string TempPath(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / "springbok_checkpoint_test";
  fs::create_directories(dir);
  return (dir / name).string();
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void WriteAll(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

// Expects fn() to throw a std::runtime_error whose message contains every one of `parts`.
template <typename Fn>
void ExpectError(const Fn& fn, std::initializer_list<std::string> parts) {
  try {
    fn();
    ADD_FAILURE() << "no throw";
  } catch (const std::runtime_error& e) {
    for (const std::string& p : parts) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what() << " lacks " << p;
    }
  }
}

std::string SamplePayload() {
  CheckpointWriter w;
  w.U64(42);
  w.I64(-7);
  w.F32(1.5f);
  w.F64(-2.25);
  const float f[3] = {1, 2, 3};
  w.Floats(f, 3);
  const double d[2] = {0.5, 0.25};
  w.Doubles(d, 2);
  w.Ints({4, 5});
  w.Bytes("env");
  std::mt19937_64 rng(9);
  rng();
  w.Rng(rng);
  return w.payload();
}

TEST(CheckpointTest, RoundTripsEveryFieldKind) {
  const std::string path = TempPath("round_trip.ckpt");
  WriteCheckpointFile(path, SamplePayload());
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  CheckpointReader r(path, ReadCheckpointFile(path));
  EXPECT_EQ(r.U64("u"), 42u);
  EXPECT_EQ(r.I64("i"), -7);
  EXPECT_EQ(r.F32("f"), 1.5f);
  EXPECT_EQ(r.F64("d"), -2.25);
  float f[3];
  r.Floats("floats", f, 3);
  EXPECT_EQ(f[2], 3.0f);
  double d[2];
  r.Doubles("doubles", d, 2);
  EXPECT_EQ(d[1], 0.25);
  EXPECT_EQ(r.Ints("ints"), (std::vector<int>{4, 5}));
  EXPECT_EQ(r.Bytes("bytes"), "env");
  std::mt19937_64 want(9), got;
  want();
  r.Rng("rng", &got);
  EXPECT_EQ(got(), want());
  r.ExpectEnd();
}

TEST(CheckpointTest, CorruptedTruncatedAndWrongVersionFilesGiveClearErrors) {
  const std::string path = TempPath("bad.ckpt");
  WriteCheckpointFile(path, SamplePayload());
  const std::string good = ReadAll(path);

  std::string corrupted = good;
  corrupted[good.size() - 10] ^= 0x40;
  WriteAll(path, corrupted);
  ExpectError([&] { ReadCheckpointFile(path); }, {path, "checksum mismatch", "corrupted"});

  WriteAll(path, good.substr(0, good.size() - 5));
  ExpectError([&] { ReadCheckpointFile(path); }, {path, "truncated"});
  WriteAll(path, good.substr(0, 20));
  ExpectError([&] { ReadCheckpointFile(path); }, {path, "truncated", "header"});

  std::string version = good;
  version[8] = 7;
  WriteAll(path, version);
  ExpectError([&] { ReadCheckpointFile(path); }, {path, "format version 7", "reads version 1"});

  std::string magic = good;
  magic[0] = 'X';
  WriteAll(path, magic);
  ExpectError([&] { ReadCheckpointFile(path); }, {path, "not a springbok checkpoint"});

  ExpectError([&] { ReadCheckpointFile(TempPath("missing.ckpt")); },
              {"missing.ckpt", "cannot open"});
}

TEST(CheckpointTest, ReaderNamesTheFieldThatDoesNotFit) {
  const std::string path = TempPath("fields.ckpt");
  WriteCheckpointFile(path, SamplePayload());
  {
    CheckpointReader r(path, ReadCheckpointFile(path));
    ExpectError([&] { r.F32("iteration"); }, {path, "field 'iteration'", "kind"});
  }
  {
    CheckpointReader r(path, ReadCheckpointFile(path));
    r.U64("u"), r.I64("i"), r.F32("f"), r.F64("d");
    float f[4];
    ExpectError([&] { r.Floats("theta", f, 4); }, {"field 'theta'", "3 entries, expected 4"});
  }
  {
    CheckpointReader r(path, ReadCheckpointFile(path));
    r.U64("u");
    ExpectError([&] { r.ExpectEnd(); }, {"unread bytes"});
  }
  {
    CheckpointWriter w;
    w.U64(1);
    CheckpointReader r(path, w.payload());
    r.U64("u");
    ExpectError([&] { r.U64("adam.step"); }, {"field 'adam.step'", "payload ends early"});
  }
}

TEST(CheckpointTest, FailedWriteLeavesTheOldFileIntact) {
  const std::string path = TempPath("keep.ckpt");
  WriteCheckpointFile(path, SamplePayload());
  const std::string before = ReadAll(path);
  ExpectError([&] { WriteCheckpointFile(TempPath("no_such_dir/x.ckpt"), "payload"); },
              {"no_such_dir/x.ckpt", "cannot open"});
  EXPECT_EQ(ReadAll(path), before);
}

}  // namespace
}  // namespace springbok::ppo
