#include "terrains/curriculum.h"

#include <gtest/gtest.h>

#include <set>
#include <stdexcept>
#include <string>

#include "terrains/random.h"

namespace springbok::terrains {
namespace {

CurriculumParams SmallParams() {
  CurriculumParams p;
  p.num_rows = 3;
  p.columns = {TerrainType::kRough, TerrainType::kStairsUp};
  p.tile_size = 4.0;
  p.cell_size = 0.1;
  p.border = 1.0;
  p.platform_size = 1.0;
  p.max_init_row = 1;
  p.seed = 77;
  return p;
}

TEST(CurriculumTest, WorldHoldsEveryTileAtItsPlace) {
  const Curriculum cur(SmallParams());
  const Heightfield& world = cur.world();
  EXPECT_EQ(world.nx(), 2 * 10 + 3 * 40 + 1);
  EXPECT_EQ(world.ny(), 2 * 10 + 2 * 40 + 1);
  EXPECT_DOUBLE_EQ(world.origin().x(), -1.0);
  EXPECT_DOUBLE_EQ(cur.tile_side(), 4.0);
  for (int r = 0; r < 3; ++r) {
    EXPECT_DOUBLE_EQ(cur.Difficulty(r), 0.5 * r);
    for (int c = 0; c < 2; ++c) {
      GeneratorParams gp;
      gp.size_x = gp.size_y = 4.0;
      gp.platform_size = 1.0;
      gp.difficulty = 0.5 * r;
      gp.seed = HashKeys(77, r, c, 0);
      const Heightfield tile = Generate(cur.Type(c), gp);
      // Tile vertices except the shared last line, which belongs to the next tile.
      for (int b = 0; b < 40; ++b) {
        for (int a = 0; a < 40; ++a) {
          ASSERT_EQ(world.VertexHeight(10 + 40 * r + a, 10 + 40 * c + b), tile.VertexHeight(a, b));
          ASSERT_EQ(world.CellMode(10 + 40 * r + a, 10 + 40 * c + b), tile.CellMode(a, b));
        }
      }
    }
  }
  // The border is flat ground.
  EXPECT_EQ(world.MaxHeight(-1.0, -1.0, -0.05, 9.0), 0.0);
  // The top stairs tile rises to its platform: steps 0.05 + 0.15 * 1, (4 - 1) / 2 / 0.3 = 5 of
  // them; the centre is the spawn point.
  const Eigen::Vector3d centre = cur.TileCentre({2, 1});
  EXPECT_DOUBLE_EQ(centre.x(), 10.0);
  EXPECT_DOUBLE_EQ(centre.y(), 6.0);
  EXPECT_NEAR(centre.z(), 5 * 0.2, 1e-12);
  EXPECT_THROW(cur.TileCentre({3, 0}), std::out_of_range);
}

TEST(CurriculumTest, PromotionAndDemotionRule) {
  const Curriculum cur(SmallParams());  // tile side 4 m: promotion beyond 2 m off the platform
  const Tile mid{1, 1};
  // Travel{off_platform, path, commanded}
  EXPECT_EQ(cur.NextTile(mid, {2.01, 2.5, 3.0}, 0, 0), (Tile{2, 1}));  // half a tile on terrain
  EXPECT_EQ(cur.NextTile(mid, {2.0, 2.5, 3.0}, 0, 0), (Tile{1, 1}));   // exactly half: stays
  EXPECT_EQ(cur.NextTile(mid, {0.0, 1.6, 3.0}, 0, 0), (Tile{1, 1}));   // >= half the command
  EXPECT_EQ(cur.NextTile(mid, {0.0, 1.4, 3.0}, 0, 0), (Tile{0, 1}));   // < half the command: down
  EXPECT_EQ(cur.NextTile(mid, {2.5, 2.5, 10.0}, 0, 0), (Tile{2, 1}));  // up wins over down
  // A long path on the platform alone (walking small circles) is no promotion.
  EXPECT_EQ(cur.NextTile(mid, {1.9, 12.0, 12.0}, 0, 0), (Tile{1, 1}));
  EXPECT_EQ(cur.NextTile({0, 0}, {0.0, 0.0, 3.0}, 0, 0), (Tile{0, 0}));  // clamped at the bottom
  EXPECT_EQ(cur.NextTile({0, 0}, {0.0, 0.0, 0.0}, 0, 0), (Tile{0, 0}));  // zero command: stays
}

TEST(CurriculumTest, OffPlatformIsOutsideTheSpawnSquare) {
  const Curriculum cur(SmallParams());
  const double half = 0.5 * cur.params().platform_size;
  const Eigen::Vector3d spawn = cur.TileCentre({1, 1});
  EXPECT_FALSE(cur.OffPlatform(spawn, spawn.x(), spawn.y()));
  EXPECT_FALSE(cur.OffPlatform(spawn, spawn.x() + half, spawn.y() - half));  // on the corner
  EXPECT_TRUE(cur.OffPlatform(spawn, spawn.x() + half + 1e-9, spawn.y()));
  EXPECT_TRUE(cur.OffPlatform(spawn, spawn.x(), spawn.y() - half - 1e-9));
}

TEST(CurriculumTest, BeatingTheTopRowSendsToASeededRandomRow) {
  const Curriculum cur(SmallParams());
  const Travel solved{3.0, 3.0, 1.0};
  std::set<int> rows;
  for (std::uint64_t episode = 0; episode < 60; ++episode) {
    const Tile next = cur.NextTile({2, 0}, solved, 5, episode);
    EXPECT_EQ(next, cur.NextTile({2, 0}, solved, 5, episode));  // deterministic
    EXPECT_EQ(next.col, 0);
    ASSERT_GE(next.row, 0);
    ASSERT_LT(next.row, 3);
    rows.insert(next.row);
  }
  EXPECT_EQ(rows.size(), 3u);  // all rows are reachable
  // Without solving the top row it stays there.
  EXPECT_EQ(cur.NextTile({2, 0}, {1.9, 1.9, 1.0}, 5, 0), (Tile{2, 0}));
}

TEST(CurriculumTest, InitialTilesCycleColumnsAndStayLow) {
  const Curriculum cur(SmallParams());
  std::set<int> rows;
  for (int env = 0; env < 100; ++env) {
    const Tile t = cur.InitialTile(env);
    EXPECT_EQ(t.col, env % 2);
    ASSERT_GE(t.row, 0);
    ASSERT_LE(t.row, 1);
    EXPECT_EQ(t, cur.InitialTile(env));
    rows.insert(t.row);
  }
  EXPECT_EQ(rows.size(), 2u);
}

TEST(CurriculumTest, MinInitRowPinsTheStartRow) {
  CurriculumParams p = SmallParams();
  p.min_init_row = 2;
  p.max_init_row = 9;  // clamped to the top row, 2
  const Curriculum cur(p);
  for (int env = 0; env < 20; ++env) EXPECT_EQ(cur.InitialTile(env).row, 2);
  p.min_init_row = 3;  // above the clamped maximum
  EXPECT_THROW(Curriculum{p}, std::invalid_argument);
  p.min_init_row = -1;
  EXPECT_THROW(Curriculum{p}, std::invalid_argument);
}

TEST(CurriculumTest, SameSeedSameWorld) {
  const Curriculum a(SmallParams()), b(SmallParams());
  EXPECT_TRUE(std::equal(a.world().heights().begin(), a.world().heights().end(),
                         b.world().heights().begin()));
  CurriculumParams p = SmallParams();
  p.seed = 78;
  const Curriculum c(p);
  EXPECT_FALSE(std::equal(a.world().heights().begin(), a.world().heights().end(),
                          c.world().heights().begin()));
}

TEST(CurriculumTest, RejectsBadConfiguration) {
  CurriculumParams p = SmallParams();
  p.num_rows = 0;
  EXPECT_THROW(Curriculum{p}, std::invalid_argument);
  p = SmallParams();
  p.columns.clear();
  EXPECT_THROW(Curriculum{p}, std::invalid_argument);
  p = SmallParams();
  p.tile_size = -1.0;
  EXPECT_THROW(Curriculum{p}, std::invalid_argument);
  p = SmallParams();
  p.tile_size = 1e9;  // a grid of 1e20 vertices
  try {
    Curriculum{p};
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("heightfield vertices"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace springbok::terrains
