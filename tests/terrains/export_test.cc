#include "terrains/export.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "terrains/atomic_file.h"
#include "terrains/generators.h"

namespace springbok::terrains {
namespace {

std::string TempPath(const std::string& name) { return ::testing::TempDir() + "/" + name; }

struct Pgm {
  int width = 0, height = 0, maxval = 0;
  std::vector<int> grey;  // row-major, top row first
};

// Reads a P5 PGM with 16-bit samples, skipping header comments.
Pgm ReadPgm(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string magic;
  in >> magic;
  EXPECT_EQ(magic, "P5");
  Pgm pgm;
  int* fields[3] = {&pgm.width, &pgm.height, &pgm.maxval};
  for (int k = 0; k < 3;) {
    in >> std::ws;
    if (in.peek() == '#') {
      std::string comment;
      std::getline(in, comment);
      continue;
    }
    in >> *fields[k++];
  }
  in.get();  // the single whitespace before the raster
  for (int k = 0; k < pgm.width * pgm.height; ++k) {
    const int hi = in.get(), lo = in.get();
    pgm.grey.push_back(hi << 8 | lo);
  }
  EXPECT_TRUE(in.good());
  EXPECT_EQ(in.get(), std::char_traits<char>::eof());  // nothing after the raster
  return pgm;
}

struct Obj {
  std::vector<Eigen::Vector3d> v;
  std::vector<std::array<int, 3>> f;  // 0-based
};

Obj ReadObj(const std::string& path) {
  std::ifstream in(path);
  Obj obj;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::string tag;
    s >> tag;
    if (tag == "v") {
      Eigen::Vector3d p;
      s >> p.x() >> p.y() >> p.z();
      obj.v.push_back(p);
    } else if (tag == "f") {
      std::array<int, 3> t;
      s >> t[0] >> t[1] >> t[2];
      for (int& k : t) --k;
      obj.f.push_back(t);
    }
    EXPECT_FALSE(s.fail()) << line;
  }
  return obj;
}

Eigen::Vector3d FaceNormal(const Obj& obj, const std::array<int, 3>& t) {
  const Eigen::Vector3d& a = obj.v[t[0]];
  return (obj.v[t[1]] - a).cross(obj.v[t[2]] - a);
}

TEST(ExportTest, PgmRoundTripsTheHeights) {
  const std::vector<double> h = {0.0, 0.5, 1.0, 0.25, -1.0, 2.0};  // 3 x 2, x fastest
  const Heightfield hf(3, 2, 0.1, {0, 0}, h, Interpolation::kSmooth);
  const std::string path = TempPath("heights.pgm");
  const PgmInfo info = WritePgm(hf, path);
  EXPECT_EQ(info.z_min, -1.0);
  EXPECT_EQ(info.z_max, 2.0);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  const Pgm pgm = ReadPgm(path);
  ASSERT_EQ(pgm.width, 3);
  ASSERT_EQ(pgm.height, 2);
  EXPECT_EQ(pgm.maxval, 65535);
  for (int row = 0; row < 2; ++row) {
    for (int i = 0; i < 3; ++i) {
      const double z = h[(1 - row) * 3 + i];  // top row is the largest y
      EXPECT_EQ(pgm.grey[row * 3 + i], std::lround(65535.0 * (z + 1.0) / 3.0));
    }
  }
  EXPECT_EQ(pgm.grey[0 * 3 + 1], 0);      // vertex (1, 1) = -1, the minimum
  EXPECT_EQ(pgm.grey[0 * 3 + 2], 65535);  // vertex (2, 1) = 2, the maximum
}

TEST(ExportTest, PgmOfAFlatFieldIsBlack) {
  const std::string path = TempPath("flat.pgm");
  WritePgm(Flat(GeneratorParams{}), path);
  const Pgm pgm = ReadPgm(path);
  EXPECT_EQ(pgm.width, 81);
  for (int g : pgm.grey) ASSERT_EQ(g, 0);
}

TEST(ExportTest, SmoothObjHasGridVerticesAndUpwardFaces) {
  GeneratorParams p;
  p.size_x = 1.0;
  p.size_y = 0.6;
  p.difficulty = 1.0;
  const Heightfield hf = RandomRough(p);  // 11 x 7 vertices
  const std::string path = TempPath("rough.obj");
  const ObjInfo info = WriteObj(hf, path);
  const Obj obj = ReadObj(path);
  ASSERT_EQ(obj.v.size(), 11u * 7u);
  ASSERT_EQ(obj.f.size(), 2u * 10u * 6u);
  EXPECT_EQ(info.num_vertices, obj.v.size());
  EXPECT_EQ(info.num_triangles, obj.f.size());
  for (int j = 0; j < 7; ++j) {
    for (int i = 0; i < 11; ++i) {
      EXPECT_EQ(obj.v[j * 11 + i].z(), hf.VertexHeight(i, j));  // exact round trip
    }
  }
  for (const auto& t : obj.f) {
    for (int k : t) ASSERT_TRUE(k >= 0 && k < static_cast<int>(obj.v.size()));
    EXPECT_GT(FaceNormal(obj, t).z(), 0.0);
  }
}

TEST(ExportTest, BlockyStepShowsItsVerticalWall) {
  // Two cells along x: tops 0 and 0.3, the wall in the plane x = 0.5.
  const Heightfield hf(3, 2, 0.5, {0, 0}, {0.0, 0.3, 0.3, 0.0, 0.3, 0.3}, Interpolation::kBlocky);
  const std::string path = TempPath("step.obj");
  WriteObj(hf, path);
  const Obj obj = ReadObj(path);
  ASSERT_EQ(obj.v.size(), 8u);       // four per blocky cell
  ASSERT_EQ(obj.f.size(), 4u + 2u);  // two tops of two triangles, one wall of two
  int walls = 0;
  for (const auto& t : obj.f) {
    const Eigen::Vector3d n = FaceNormal(obj, t);
    if (n.z() > 0.0) continue;  // a top
    ++walls;
    double z_lo = 1e9, z_hi = -1e9;
    for (int k : t) {
      EXPECT_EQ(obj.v[k].x(), 0.5);
      z_lo = std::min(z_lo, obj.v[k].z());
      z_hi = std::max(z_hi, obj.v[k].z());
    }
    EXPECT_EQ(z_lo, 0.0);
    EXPECT_EQ(z_hi, 0.3);
    EXPECT_LT(n.x(), 0.0);  // faces the lower cell at x < 0.5
    EXPECT_NEAR(n.normalized().z(), 0.0, 1e-15);
  }
  EXPECT_EQ(walls, 2);
}

TEST(ExportTest, StairsMeshHasWallsForEveryStepEdge) {
  GeneratorParams p;
  p.size_x = p.size_y = 2.0;
  p.platform_size = 0.2;
  const Heightfield hf = PyramidStairs(p, /*up=*/true);
  const TriangleMesh mesh = BuildMesh(hf);
  const std::size_t cells = 20u * 20u;
  ASSERT_EQ(mesh.vertices.size(), 4u * cells);
  // Every edge between two cells of different tops gives exactly two wall triangles.
  std::size_t step_edges = 0;
  for (int j = 0; j < 20; ++j) {
    for (int i = 0; i < 20; ++i) {
      if (i + 1 < 20 && hf.VertexHeight(i, j) != hf.VertexHeight(i + 1, j)) ++step_edges;
      if (j + 1 < 20 && hf.VertexHeight(i, j) != hf.VertexHeight(i, j + 1)) ++step_edges;
    }
  }
  EXPECT_GT(step_edges, 0u);
  EXPECT_EQ(mesh.triangles.size(), 2u * cells + 2u * step_edges);
}

TEST(ExportTest, UnwritablePathThrowsAndLeavesNothing) {
  const Heightfield hf = Flat(GeneratorParams{});
  EXPECT_THROW(WritePgm(hf, "/nonexistent_dir/x.pgm"), std::runtime_error);
  EXPECT_THROW(WriteObj(hf, "/nonexistent_dir/x.obj"), std::runtime_error);
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// AtomicFiles (terrains/atomic_file.h): a set of outputs is replaced together or not at all, and
// a target that cannot be written is refused when it is opened, before any work.
TEST(AtomicFilesTest, ReplacesTheSetTogetherOrLeavesItAsItWas) {
  const std::string dir = TempPath("atomic_files");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir + "/a_directory");
  const std::string a = dir + "/a.txt", b = dir + "/b.txt";
  std::ofstream(a) << "old a";
  std::ofstream(b) << "old b";
  {
    AtomicFiles files;
    files.Open(a) << "new a";
    files.Open(b) << "new b";
    EXPECT_EQ(ReadAll(a), "old a");  // nothing replaced before the commit
    files.Commit();
  }
  EXPECT_EQ(ReadAll(a), "new a");
  EXPECT_EQ(ReadAll(b), "new b");
  {
    AtomicFiles files;
    files.Open(a) << "newer a";
    EXPECT_THROW(files.Open(dir + "/a_directory"), std::runtime_error);
    EXPECT_THROW(files.Open(dir + "/missing/c.txt"), std::runtime_error);
  }  // abandoned: its temporaries go
  EXPECT_EQ(ReadAll(a), "new a");
  // A rename that fails after the first file of the set is in place puts that one back: a's
  // previous content, the directory that took b's place untouched.
  {
    AtomicFiles files;
    files.Open(a) << "newest a";
    files.Open(b) << "newest b";
    std::filesystem::remove(b);
    std::filesystem::create_directories(b + "/inside");
    EXPECT_THROW(files.Commit(), std::runtime_error);
  }
  EXPECT_EQ(ReadAll(a), "new a");
  EXPECT_TRUE(std::filesystem::is_directory(b + "/inside"));
  int entries = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 3) << "a temporary or backup file was left behind";
}

}  // namespace
}  // namespace springbok::terrains
