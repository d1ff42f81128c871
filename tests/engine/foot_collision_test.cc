// Foot-sphere collision against heightfields: analytic planes and steps, brute-force sampling of
// smooth fields, a free-ball check on generated terrains, the border continuation, allocation.
#include "engine/foot_collision.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include "engine/kinematics.h"
#include "robots/anymal_c.h"
#include "terrains/generators.h"
#include "tests/support/alloc_counter.h"

namespace springbok::engine {
namespace {

using terrains::Heightfield;
using terrains::Interpolation;

// A grid of nx x ny vertices spaced `cell` apart from `origin`, vertex heights z(x, y).
Heightfield FieldOf(int nx, int ny, double cell, const Eigen::Vector2d& origin,
                    const std::function<double(double, double)>& z, Interpolation mode) {
  std::vector<double> heights(static_cast<std::size_t>(nx) * ny);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      heights[static_cast<std::size_t>(j) * nx + i] =
          z(origin.x() + i * cell, origin.y() + j * cell);
    }
  }
  return Heightfield(nx, ny, cell, origin, std::move(heights), mode);
}

// A blocky step: cells 0.1 m wide on [0, 1.9]^2, top 0 for x < 1 and kStepHeight for x >= 1.
constexpr double kStepHeight = 0.15;
constexpr double kRiserX = 1.0;
Heightfield BlockyStep() {
  return FieldOf(
      20, 20, 0.1, Eigen::Vector2d::Zero(),
      [](double x, double) { return x >= kRiserX - 1e-9 ? kStepHeight : 0.0; },
      Interpolation::kBlocky);
}

// Terrain side of a point: inside the solid iff below Height().
bool Inside(const Heightfield& terrain, const Vec3& p) {
  return p.z() < terrain.Height(p.x(), p.y());
}

class FootCollisionTest : public ::testing::Test {
 protected:
  FootCollisionTest() : model_(robots::AnymalC()), data_(model_) { ParkFeet(); }

  // All feet far above any test terrain.
  void ParkFeet() {
    for (int l = 0; l < kNumLegs; ++l) data_.p_WF[l] = Vec3(0.0, 0.0, 100.0);
  }

  // Contacts with foot 0 at c and the other feet parked.
  ContactSet CollideOne(const Heightfield& terrain, const Vec3& c) {
    ParkFeet();
    data_.p_WF[0] = c;
    ContactSet contacts;
    CollideFeet(model_, terrain, data_, &contacts);
    return contacts;
  }

  double r() const { return model_.foot_radius; }
  double margin() const { return model_.options.contact_margin; }

  Model model_;
  Data data_;
};

TEST_F(FootCollisionTest, FlatPlaneGivesExactDepthAndVerticalNormal) {
  constexpr double kH = 0.37;
  const Heightfield flat = FieldOf(
      20, 20, 0.1, Eigen::Vector2d(-1.0, -1.0), [](double, double) { return kH; },
      Interpolation::kSmooth);
  // Cell interior, on a vertex, on an edge, elsewhere; heights from deep to within the margin.
  const std::vector<Eigen::Vector2d> xy = {{0.13, 0.27}, {0.2, 0.3}, {0.25, -0.4}, {-0.66, 0.5}};
  for (const double gap : {-0.045, -0.02, 0.0, 0.003, 0.0049}) {
    for (int l = 0; l < kNumLegs; ++l) {
      data_.p_WF[l] = Vec3(xy[l].x(), xy[l].y(), kH + r() + gap);
    }
    ContactSet contacts;
    CollideFeet(model_, flat, data_, &contacts);
    ASSERT_EQ(contacts.count, kNumLegs) << "gap " << gap;
    for (int l = 0; l < kNumLegs; ++l) {
      const Contact& c = contacts.contacts[l];
      EXPECT_EQ(c.leg, l);
      EXPECT_EQ(c.body, 1 + 3 * l + 2);
      EXPECT_EQ(c.shape, -1);
      EXPECT_EQ(c.n_W, Vec3::UnitZ());
      EXPECT_NEAR(c.depth, r() - (data_.p_WF[l].z() - kH), 1e-15);
      EXPECT_EQ(c.p_W, Vec3(data_.p_WF[l] - r() * Vec3::UnitZ()));
    }
  }
}

TEST_F(FootCollisionTest, TiltedPlaneMatchesAnalyticDistance) {
  constexpr double kA = 0.3, kB = -0.2, kC = 0.1;  // z = a x + b y + c
  const Heightfield plane = FieldOf(
      40, 40, 0.07, Eigen::Vector2d::Zero(),
      [](double x, double y) { return kA * x + kB * y + kC; }, Interpolation::kSmooth);
  const Vec3 n = Vec3(-kA, -kB, 1.0).normalized();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> uxy(0.5, 2.2), us(-0.025, 0.034);
  for (int k = 0; k < 200; ++k) {
    const double x = uxy(rng), y = uxy(rng), s = us(rng);
    const Vec3 c = Vec3(x, y, kA * x + kB * y + kC) + s * n;  // signed distance s to the plane
    const ContactSet contacts = CollideOne(plane, c);
    ASSERT_EQ(contacts.count, 1);
    const Contact& contact = contacts.contacts[0];
    EXPECT_NEAR(contact.depth, r() - s, 1e-9);
    EXPECT_NEAR((contact.n_W - n).norm(), 0.0, 1e-9);
    EXPECT_NEAR((contact.p_W - (c - r() * n)).norm(), 0.0, 1e-9);
  }
}

TEST_F(FootCollisionTest, FootAgainstRiserGetsHorizontalNormal) {
  const Heightfield step = BlockyStep();
  for (const double gap : {-0.01, 0.0, 0.003}) {
    const Vec3 c(kRiserX - r() - gap, 0.95, 0.06);  // low side, below the step's top
    const ContactSet contacts = CollideOne(step, c);
    ASSERT_EQ(contacts.count, 1);
    EXPECT_NEAR((contacts.contacts[0].n_W - Vec3(-1.0, 0.0, 0.0)).norm(), 0.0, 1e-12);
    EXPECT_NEAR(contacts.contacts[0].depth, -gap, 1e-12);
  }
}

// A foot in the corner of a stair, overlapping the tread by 2 mm and the riser by 4 mm: two
// contacts, the tread's (normal up) and the riser's (normal away from the step), each at its own
// depth, the deeper (the riser) first.
TEST_F(FootCollisionTest, FootInStairCornerTouchesTreadAndRiser) {
  const Heightfield step = BlockyStep();
  constexpr double kRiserOverlap = 0.004, kTreadOverlap = 0.002;
  const Vec3 c(kRiserX - r() + kRiserOverlap, 0.95, r() - kTreadOverlap);
  const ContactSet contacts = CollideOne(step, c);
  ASSERT_EQ(contacts.count, 2);
  const Contact& riser = contacts.contacts[0];
  const Contact& tread = contacts.contacts[1];
  EXPECT_NEAR((riser.n_W - Vec3(-1.0, 0.0, 0.0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(riser.depth, kRiserOverlap, 1e-12);
  EXPECT_NEAR((riser.p_W - (c - r() * riser.n_W)).norm(), 0.0, 1e-12);
  EXPECT_EQ(tread.n_W, Vec3::UnitZ());
  EXPECT_NEAR(tread.depth, kTreadOverlap, 1e-12);
  EXPECT_NEAR((tread.p_W - (c - r() * Vec3::UnitZ())).norm(), 0.0, 1e-12);
  for (const Contact& k : {riser, tread}) {
    EXPECT_EQ(k.leg, 0);
    EXPECT_EQ(k.body, 3);
  }
  // Farther from the riser than the detection range: the tread alone.
  const ContactSet tread_only = CollideOne(step, Vec3(kRiserX - r() - margin() - 1e-6, 0.95, r()));
  ASSERT_EQ(tread_only.count, 1);
  EXPECT_EQ(tread_only.contacts[0].n_W, Vec3::UnitZ());
}

// A foot in a V-shaped valley of smooth cells, z = s |x - 1|, touching both slopes: one contact
// per slope with that slope's normal and depth.
TEST_F(FootCollisionTest, FootInValleyTouchesBothSlopes) {
  constexpr double kS = 0.5, kSink = 0.003;
  const Heightfield valley = FieldOf(
      21, 21, 0.1, Eigen::Vector2d::Zero(), [](double x, double) { return kS * std::abs(x - 1.0); },
      Interpolation::kSmooth);
  // On the crease's vertical, the centre at distance r - kSink from both planes.
  const Vec3 c(1.0, 0.93, (r() - kSink) * std::sqrt(1.0 + kS * kS));
  const ContactSet contacts = CollideOne(valley, c);
  ASSERT_EQ(contacts.count, 2);
  for (int k = 0; k < 2; ++k) {
    const Contact& contact = contacts.contacts[k];
    const double side = contact.n_W.x() > 0.0 ? -1.0 : 1.0;  // the slope of x > 1 faces -x
    const Vec3 n = Vec3(-side * kS, 0.0, 1.0).normalized();
    EXPECT_NEAR((contact.n_W - n).norm(), 0.0, 1e-9);
    EXPECT_NEAR(contact.depth, kSink, 1e-9);
  }
  EXPECT_LT(contacts.contacts[0].n_W.x() * contacts.contacts[1].n_W.x(), 0.0);
}

TEST_F(FootCollisionTest, FootOverStepEdgeGetsEdgeNormal) {
  const Heightfield step = BlockyStep();
  const Vec3 edge(kRiserX, 0.95, kStepHeight);
  const Vec3 c = edge + Vec3(-0.01, 0.0, 0.015);
  const ContactSet contacts = CollideOne(step, c);
  ASSERT_EQ(contacts.count, 1);
  const Vec3 n = (c - edge).normalized();
  EXPECT_NEAR((contacts.contacts[0].n_W - n).norm(), 0.0, 1e-12);
  EXPECT_NEAR(contacts.contacts[0].depth, r() - (c - edge).norm(), 1e-12);
}

TEST_F(FootCollisionTest, FootInsideBlockIsPushedOutTheShortestWay) {
  const Heightfield step = BlockyStep();
  // 1 cm behind the riser, 5 cm under the top: out through the riser.
  ContactSet contacts = CollideOne(step, Vec3(kRiserX + 0.01, 0.95, kStepHeight - 0.05));
  ASSERT_EQ(contacts.count, 1);
  EXPECT_NEAR((contacts.contacts[0].n_W - Vec3(-1.0, 0.0, 0.0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(contacts.contacts[0].depth, r() + 0.01, 1e-12);
  // Far from the walls, 4 cm under the top: straight up.
  contacts = CollideOne(step, Vec3(kRiserX + 0.5, 0.95, kStepHeight - 0.04));
  ASSERT_EQ(contacts.count, 1);
  EXPECT_EQ(contacts.contacts[0].n_W, Vec3::UnitZ());
  EXPECT_NEAR(contacts.contacts[0].depth, r() + 0.04, 1e-12);
}

TEST_F(FootCollisionTest, FootDeepUnderSmoothGroundGetsVerticalNormal) {
  const Heightfield flat = FieldOf(
      10, 10, 0.1, Eigen::Vector2d::Zero(), [](double, double) { return 0.0; },
      Interpolation::kSmooth);
  const ContactSet contacts = CollideOne(flat, Vec3(0.43, 0.51, -0.5));
  ASSERT_EQ(contacts.count, 1);
  EXPECT_EQ(contacts.contacts[0].n_W, Vec3::UnitZ());
  EXPECT_NEAR(contacts.contacts[0].depth, r() + 0.5, 1e-12);
}

TEST_F(FootCollisionTest, NoContactBeyondTheMargin) {
  constexpr double kEps = 1e-7;
  const Heightfield step = BlockyStep();
  const double reach = r() + margin();
  // Above the low top.
  EXPECT_EQ(CollideOne(step, Vec3(0.45, 0.5, reach + kEps)).count, 0);
  EXPECT_EQ(CollideOne(step, Vec3(0.45, 0.5, reach - kEps)).count, 1);
  // In front of the riser, with the low top farther away than the margin.
  EXPECT_EQ(CollideOne(step, Vec3(kRiserX - reach - kEps, 0.5, 0.06)).count, 0);
  const ContactSet near = CollideOne(step, Vec3(kRiserX - reach + kEps, 0.5, 0.06));
  ASSERT_EQ(near.count, 1);
  EXPECT_NEAR((near.contacts[0].n_W - Vec3(-1.0, 0.0, 0.0)).norm(), 0.0, 1e-12);
}

// Brute-force distance from c to the graph of Height(): a dense grid over the square within the
// vertical distance of c (which bounds the nearest point), refined around the best sample.
double BruteForceDistance(const Heightfield& terrain, const Vec3& c) {
  const auto dist = [&](double x, double y) {
    return (c - Vec3(x, y, terrain.Height(x, y))).norm();
  };
  const double reach = std::abs(c.z() - terrain.Height(c.x(), c.y())) + 1e-9;
  constexpr int kN = 200;
  const double step = 2.0 * reach / kN;
  double best = std::numeric_limits<double>::infinity(), bx = c.x(), by = c.y();
  for (int a = 0; a <= kN; ++a) {
    for (int b = 0; b <= kN; ++b) {
      const double x = c.x() - reach + a * step, y = c.y() - reach + b * step;
      const double d = dist(x, y);
      if (d < best) {
        best = d;
        bx = x;
        by = y;
      }
    }
  }
  // Refine: the nearest point may sit on a crease between cells, where the distance has a kink
  // and the sampling error is first order in the spacing.
  constexpr int kM = 40;
  double spacing = step;
  for (int level = 0; level < 4; ++level) {
    const double fine = 2.0 * spacing / kM;
    const double x0 = bx - spacing, y0 = by - spacing;
    for (int a = 0; a <= kM; ++a) {
      for (int b = 0; b <= kM; ++b) {
        const double x = x0 + a * fine, y = y0 + b * fine;
        const double d = dist(x, y);
        if (d < best) {
          best = d;
          bx = x;
          by = y;
        }
      }
    }
    spacing = fine;
  }
  return best;
}

// Checks the nearest point of a smooth field against brute force, and that it lies on Height().
void ExpectMatchesBruteForce(const Heightfield& terrain, const Vec3& c) {
  const TerrainProximity prox = NearestTerrainPoint(terrain, c, 0.035);
  const double brute = BruteForceDistance(terrain, c);
  EXPECT_LE(std::abs(prox.distance), brute + 1e-6) << "c = " << c.transpose();
  EXPECT_GE(std::abs(prox.distance), brute - 1e-6) << "c = " << c.transpose();
  EXPECT_EQ(prox.distance < 0.0, Inside(terrain, c));
  EXPECT_NEAR(terrain.Height(prox.p_W.x(), prox.p_W.y()), prox.p_W.z(), 1e-9);
  EXPECT_NEAR((c - prox.p_W).norm(), std::abs(prox.distance), 1e-12);
  EXPECT_NEAR((c - prox.p_W - prox.distance * prox.n_W).norm(), 0.0, 1e-9);
}

TEST(FootCollisionNearest, RandomRoughFieldMatchesBruteForce) {
  // 0.05 m cells make the patches twisted enough for the non-convex search to be needed.
  for (const double cell : {0.1, 0.05}) {
    terrains::GeneratorParams params;
    params.size_x = params.size_y = 2.0;
    params.cell_size = cell;
    params.difficulty = 1.0;
    params.seed = 11;
    const Heightfield rough = terrains::RandomRough(params);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> uxy(0.3, 1.7), uz(-0.015, 0.035);
    for (int k = 0; k < 100; ++k) {
      const double x = uxy(rng), y = uxy(rng);
      ExpectMatchesBruteForce(rough, Vec3(x, y, rough.Height(x, y) + uz(rng)));
    }
  }
}

// On a level terrain NearestTerrainPoint and NearestTerrainFeatures answer straight away; the
// general searches give the same distance and point. The second terrain is the first with one
// vertex 2 m away raised, which turns the general search on without changing anything near the
// query points.
TEST(FootCollisionNearest, LevelTerrainShortcutEqualsTheSearch) {
  for (const Interpolation mode : {Interpolation::kSmooth, Interpolation::kBlocky}) {
    std::vector<double> h(41 * 41, 0.3);
    const Heightfield level(41, 41, 0.1, {-2.0, -2.0}, h, mode);
    h[0] = 1.3;  // vertex (0, 0), at (-2, -2)
    const Heightfield general(41, 41, 0.1, {-2.0, -2.0}, h, mode);
    ASSERT_EQ(level.min_height(), level.max_height());
    ASSERT_NE(general.min_height(), general.max_height());
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> uxy(-0.5, 1.5), uz(0.05, 0.55);
    for (int k = 0; k < 300; ++k) {
      const Vec3 p(uxy(rng), uxy(rng), uz(rng));  // 0.25 m below to 0.25 m above the ground
      const TerrainProximity a = NearestTerrainPoint(level, p, 0.04);
      const TerrainProximity b = NearestTerrainPoint(general, p, 0.04);
      ASSERT_EQ(a.distance, b.distance) << p.transpose();
      ASSERT_EQ(a.p_W, b.p_W) << p.transpose();
      // The search normalises the offset, (1 / |d|) d: (0, 0, 1) to rounding, and exactly here.
      ASSERT_EQ(a.n_W, Vec3::UnitZ());
      ASSERT_LT((a.n_W - b.n_W).norm(), 1e-15) << p.transpose();
      EXPECT_DOUBLE_EQ(a.distance, p.z() - 0.3);
      // The feature search: on the level terrain straight away, on the other through its check
      // that the window around p is level (or, inside, the search above); the same answer.
      std::array<TerrainProximity, kMaxFeatureContacts> fa, fb;
      const int na = NearestTerrainFeatures(level, p, 0.04, &fa);
      const int nb = NearestTerrainFeatures(general, p, 0.04, &fb);
      ASSERT_EQ(na, nb) << p.transpose();
      ASSERT_EQ(na, p.z() - 0.3 < 0.04 ? 1 : 0) << p.transpose();
      if (na == 1) {
        ASSERT_EQ(fa[0].distance, fb[0].distance) << p.transpose();
        ASSERT_EQ(fa[0].p_W, fb[0].p_W) << p.transpose();
        ASSERT_LT((fa[0].n_W - fb[0].n_W).norm(), 1e-15) << p.transpose();
      }
    }
  }
}

// A terrain of smooth cells only has no walls, and the searches skip them there
// (Heightfield::all_smooth). The second terrain is the first with one corner cell, 2 m from the
// query points, made blocky: it turns the wall tests back on without changing the surface near
// the queries. Both give the same features: the same distances to 1e-12 m, the points to 1e-10 m
// (the two searches are compiled differently, and where Newton's last step falls differs by
// rounding: 7e-12 m seen).
TEST(FootCollisionNearest, SmoothTerrainSkipsTheWallsWithTheSameResults) {
  terrains::GeneratorParams params;
  params.size_x = params.size_y = 4.0;
  params.difficulty = 1.0;
  params.seed = 12;
  const Heightfield smooth = terrains::RandomRough(params);
  std::vector<Interpolation> modes(smooth.cell_modes().begin(), smooth.cell_modes().end());
  modes[0] = Interpolation::kBlocky;  // cell (0, 0), at (0, 0)-(0.1, 0.1)
  const Heightfield mixed(smooth.nx(), smooth.ny(), smooth.cell_size(), smooth.origin(),
                          std::vector<double>(smooth.heights().begin(), smooth.heights().end()),
                          modes);
  ASSERT_TRUE(smooth.all_smooth());
  ASSERT_FALSE(mixed.all_smooth());
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> uxy(1.5, 2.5), uz(-0.01, 0.06);
  int multiple = 0;
  for (int k = 0; k < 500; ++k) {
    const double x = uxy(rng), y = uxy(rng);
    const Vec3 c(x, y, smooth.Height(x, y) + uz(rng));
    SCOPED_TRACE(::testing::Message() << "c = " << c.transpose());
    const TerrainProximity a = NearestTerrainPoint(smooth, c, 0.05);
    const TerrainProximity b = NearestTerrainPoint(mixed, c, 0.05);
    EXPECT_NEAR(a.distance, b.distance, 1e-12);
    EXPECT_LT((a.p_W - b.p_W).norm(), 1e-10);
    EXPECT_LT((a.n_W - b.n_W).norm(), 1e-9);
    std::array<TerrainProximity, kMaxFeatureContacts> fa, fb;
    const int na = NearestTerrainFeatures(smooth, c, 0.05, &fa);
    const int nb = NearestTerrainFeatures(mixed, c, 0.05, &fb);
    ASSERT_EQ(na, nb);
    multiple += na > 1;
    for (int m = 0; m < na; ++m) {
      EXPECT_NEAR(fa[m].distance, fb[m].distance, 1e-12);
      EXPECT_LT((fa[m].p_W - fb[m].p_W).norm(), 1e-10);
      EXPECT_LT((fa[m].n_W - fb[m].n_W).norm(), 1e-9);
    }
  }
  EXPECT_GT(multiple, 10);  // valleys: the features beyond the nearest are compared too
}

TEST(FootCollisionNearest, TwistedSaddleMatchesBruteForce) {
  // One strongly twisted cell (z_XY = -80 /m): beyond ~1 cm from it the squared distance is not
  // convex over the cell.
  const Heightfield saddle(2, 2, 0.05, Eigen::Vector2d::Zero(), {0.0, 0.1, 0.1, 0.0},
                           Interpolation::kSmooth);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> uxy(0.0, 0.05), uz(-0.03, 0.035);
  for (int k = 0; k < 100; ++k) {
    const double x = uxy(rng), y = uxy(rng);
    ExpectMatchesBruteForce(saddle, Vec3(x, y, saddle.Height(x, y) + uz(rng)));
  }
}

TEST_F(FootCollisionTest, FootRestingOnSmoothHillsTouchesTheHeightSurface) {
  terrains::GeneratorParams params;
  params.size_x = params.size_y = 4.0;
  params.difficulty = 0.5;
  params.seed = 2;
  const Heightfield hills = terrains::PerlinHills(params);
  std::mt19937_64 rng(9);
  std::uniform_int_distribution<int> cell(5, 34);
  std::uniform_real_distribution<double> local(0.3, 0.7);
  for (int k = 0; k < 100; ++k) {
    // A surface point s in the middle of a cell, the foot centre r along the normal at s.
    const double x = (cell(rng) + local(rng)) * params.cell_size;
    const double y = (cell(rng) + local(rng)) * params.cell_size;
    const Vec3 s(x, y, hills.Height(x, y));
    const ContactSet contacts = CollideOne(hills, s + r() * hills.Normal(x, y));
    ASSERT_EQ(contacts.count, 1);
    EXPECT_NEAR(contacts.contacts[0].depth, 0.0, 1e-9);
    EXPECT_NEAR((contacts.contacts[0].p_W - s).norm(), 0.0, 1e-9);
    EXPECT_NEAR((contacts.contacts[0].n_W - hills.Normal(x, y)).norm(), 0.0, 1e-9);
  }
}

// p is on the terrain's boundary: points of both sides lie within 1e-7 m of it. (Along the
// normal alone is not enough: at a steep peak or pit vertex the ray through p can stay on one
// side.)
bool OnBoundary(const Heightfield& terrain, const Vec3& p) {
  bool inside = false, outside = false;
  for (int axis = 0; axis < 3; ++axis) {
    for (const double sign : {-1.0, 1.0}) {
      const bool in = Inside(terrain, p + sign * 1e-7 * Vec3::Unit(axis));
      inside = inside || in;
      outside = outside || !in;
    }
  }
  return inside && outside;
}

// On generated terrains of every kind: the ball of radius |distance| around the point holds no
// surface point (all of it is on the point's side), and the nearest point is on the surface.
TEST(FootCollisionNearest, GeneratedTerrainsGiveFreeBallAndBoundaryPoint) {
  using terrains::TerrainType;
  std::mt19937_64 rng(13);
  for (const TerrainType type : {TerrainType::kRough, TerrainType::kHills, TerrainType::kStairsUp,
                                 TerrainType::kSteppingStones, TerrainType::kObstacles}) {
    terrains::GeneratorParams params;
    params.size_x = params.size_y = 4.0;
    params.cell_size = 0.05;
    params.difficulty = 1.0;
    params.seed = 4;
    const Heightfield terrain = terrains::Generate(type, params);
    std::uniform_real_distribution<double> uxy(0.2, 3.8), uz(-0.06, 0.06), unit(-1.0, 1.0);
    for (int k = 0; k < 300; ++k) {
      const double x = uxy(rng), y = uxy(rng);
      const Vec3 c(x, y, terrain.Height(x, y) + uz(rng));
      const TerrainProximity prox = NearestTerrainPoint(terrain, c, 1.0);
      const double d = std::abs(prox.distance);
      SCOPED_TRACE(::testing::Message() << terrains::TerrainTypeName(type)
                                        << " c = " << c.transpose() << " d = " << prox.distance);
      ASSERT_EQ(prox.distance < 0.0, Inside(terrain, c));
      EXPECT_NEAR((c - prox.p_W).norm(), d, 1e-12);
      EXPECT_TRUE(OnBoundary(terrain, prox.p_W));
      int wrong_side = 0;
      for (int m = 0; m < 500; ++m) {
        Vec3 u(unit(rng), unit(rng), unit(rng));
        if (u.squaredNorm() > 1.0) continue;
        const Vec3 sample = c + (d * (1.0 - 1e-6) - 1e-9) * u;
        if (Inside(terrain, sample) != Inside(terrain, c)) ++wrong_side;
      }
      EXPECT_EQ(wrong_side, 0);
    }
  }
}

// NearestTerrainFeatures cross-checked with NearestTerrainPoint on generated terrains of every
// kind: the first feature point is the nearest point, every one is on the surface at its
// distance, nearest first, and no two have normals within 15 degrees.
TEST(FootCollisionNearest, FeaturePointsStartWithTheNearestAndLieOnTheSurface) {
  using terrains::TerrainType;
  std::mt19937_64 rng(17);
  int multiple = 0;
  for (const TerrainType type : {TerrainType::kRough, TerrainType::kHills, TerrainType::kStairsUp,
                                 TerrainType::kSteppingStones, TerrainType::kObstacles}) {
    terrains::GeneratorParams params;
    params.size_x = params.size_y = 4.0;
    params.difficulty = 1.0;
    params.seed = 6;
    const Heightfield terrain = terrains::Generate(type, params);
    std::uniform_real_distribution<double> uxy(0.2, 3.8), uz(0.0, 0.05);
    for (int k = 0; k < 300; ++k) {
      const double x = uxy(rng), y = uxy(rng);
      const Vec3 c(x, y, terrain.Height(x, y) + uz(rng));
      constexpr double kRange = 0.05;
      std::array<TerrainProximity, kMaxFeatureContacts> features;
      const int n = NearestTerrainFeatures(terrain, c, kRange, &features);
      const TerrainProximity nearest = NearestTerrainPoint(terrain, c, kRange);
      SCOPED_TRACE(::testing::Message()
                   << terrains::TerrainTypeName(type) << " c = " << c.transpose());
      ASSERT_EQ(n > 0, nearest.distance < kRange);
      if (n == 0) continue;
      multiple += n > 1;
      EXPECT_NEAR(features[0].distance, nearest.distance, 1e-12);
      EXPECT_NEAR((features[0].p_W - nearest.p_W).norm(), 0.0, 1e-9);
      for (int m = 0; m < n; ++m) {
        EXPECT_LT(features[m].distance, kRange);
        if (m > 0) {
          EXPECT_GE(features[m].distance, features[m - 1].distance);
        }
        EXPECT_NEAR((c - features[m].p_W).norm(), features[m].distance, 1e-12);
        EXPECT_NEAR((c - features[m].p_W - features[m].distance * features[m].n_W).norm(), 0.0,
                    1e-9);
        EXPECT_TRUE(OnBoundary(terrain, features[m].p_W));
        for (int o = 0; o < m; ++o) EXPECT_LT(features[m].n_W.dot(features[o].n_W), 0.966);
      }
    }
  }
  EXPECT_GT(multiple, 20);
}

// SegmentClearOfTerrain against two independent checks, on generated terrains of every kind (0.1
// and 0.05 m cells) and random segments near the ground, some beyond the grid's edge: where it
// certifies a segment clear, NearestTerrainPoint at 201 points along it finds the terrain
// farther than the radius, and no point of the swept sphere sampled at random is inside the solid
// (Height() alone). And it is not vacuous: it certifies most segments that clear the terrain by
// 2 cm or more.
TEST(SegmentClearance, CertifiedSegmentsClearTheTerrain) {
  using terrains::TerrainType;
  std::mt19937_64 rng(23), sphere_rng(29);  // the segments; the swept-sphere samples
  int certified = 0, clear_by_2cm = 0, certified_by_2cm = 0;
  for (const double cell : {0.1, 0.05}) {
    for (const TerrainType type :
         {TerrainType::kRough, TerrainType::kHills, TerrainType::kStairsUp,
          TerrainType::kSteppingStones, TerrainType::kObstacles, TerrainType::kSlopeUp}) {
      terrains::GeneratorParams params;
      params.size_x = params.size_y = 3.0;
      params.cell_size = cell;
      params.difficulty = 1.0;
      params.seed = 8;
      const Heightfield terrain = terrains::Generate(type, params);
      std::uniform_real_distribution<double> uxy(-0.3, 3.3), uz(0.0, 0.12), ulen(0.0, 0.3);
      std::uniform_real_distribution<double> ur(0.005, 0.05), unit(-1.0, 1.0);
      for (int k = 0; k < 400; ++k) {
        const double x = uxy(rng), y = uxy(rng);
        const Vec3 mid(x, y, terrain.Height(x, y) + uz(rng));
        const Vec3 half = 0.5 * ulen(rng) * Vec3(unit(rng), unit(rng), unit(rng)).normalized();
        const Vec3 a = mid - half, b = mid + half;
        const double radius = ur(rng);
        double nearest = std::numeric_limits<double>::infinity();
        for (int m = 0; m <= 200; ++m) {
          const Vec3 p = a + (m / 200.0) * (b - a);
          nearest = std::min(nearest, NearestTerrainPoint(terrain, p, radius + 0.05).distance);
        }
        const bool clear = SegmentClearOfTerrain(terrain, a, b, radius);
        SCOPED_TRACE(::testing::Message() << terrains::TerrainTypeName(type) << " cell " << cell
                                          << " a = " << a.transpose() << " b = " << b.transpose()
                                          << " radius " << radius << " nearest " << nearest);
        if (nearest > radius + 0.02) {
          ++clear_by_2cm;
          certified_by_2cm += clear;
        }
        if (!clear) continue;
        ++certified;
        ASSERT_GT(nearest, radius - 1e-12);
        for (int m = 0; m < 200; ++m) {
          Vec3 u(unit(sphere_rng), unit(sphere_rng), unit(sphere_rng));
          if (u.squaredNorm() > 1.0) continue;
          const Vec3 p = a +
                         std::uniform_real_distribution<double>(0.0, 1.0)(sphere_rng) * (b - a) +
                         radius * (1.0 - 1e-9) * u;
          ASSERT_FALSE(Inside(terrain, p)) << "p = " << p.transpose();
        }
      }
    }
  }
  EXPECT_GT(certified, 1000);
  EXPECT_GT(certified_by_2cm, 0.8 * clear_by_2cm) << certified_by_2cm << " of " << clear_by_2cm;
}

// Where the terrain is a plane (a tilted smooth one, a blocky top) the certificate is exact: a
// segment parallel to it at a perpendicular clearance a hair above the radius is clear, a hair
// below is not. Non-finite points and segments over too many cells get no certificate.
TEST(SegmentClearance, ExactOverPlanesAndRefusesWhatItCannotBound) {
  const Heightfield tilted = FieldOf(
      21, 21, 0.1, Eigen::Vector2d::Zero(), [](double x, double y) { return 0.3 * x - 0.2 * y; },
      Interpolation::kSmooth);
  const Vec3 n = Vec3(-0.3, 0.2, 1.0).normalized();
  const Vec3 along = Vec3(1.0, 0.0, 0.3).normalized();
  const Vec3 on(1.03, 0.97, 0.3 * 1.03 - 0.2 * 0.97);
  constexpr double kRadius = 0.03;
  for (const double scale : {1.0 + 1e-9, 1.0 - 1e-9}) {
    const Vec3 a = on + scale * kRadius * n, b = a + 0.12 * along;
    EXPECT_EQ(SegmentClearOfTerrain(tilted, a, b, kRadius), scale > 1.0) << scale;
    EXPECT_EQ(SegmentClearOfTerrain(tilted, a, a, kRadius), scale > 1.0) << scale;  // a point
  }
  const Heightfield block = BlockyStep();
  for (const double scale : {1.0 + 1e-9, 1.0 - 1e-9}) {
    const Vec3 a(0.3, 0.4, kRadius * scale), b(0.5, 0.6, kRadius * scale);  // over the floor
    EXPECT_EQ(SegmentClearOfTerrain(block, a, b, kRadius), scale > 1.0) << scale;
  }
  // Beside the riser (x = 1), below the step's top: 2 cm from it is within the radius, 4 cm is
  // clear; far above it, any segment is.
  EXPECT_FALSE(SegmentClearOfTerrain(block, Vec3(0.98, 0.5, 0.1), Vec3(0.98, 0.6, 0.1), 0.03));
  EXPECT_TRUE(SegmentClearOfTerrain(block, Vec3(0.96, 0.5, 0.1), Vec3(0.96, 0.6, 0.1), 0.03));
  EXPECT_TRUE(SegmentClearOfTerrain(block, Vec3(0.96, 0.5, 0.2), Vec3(1.2, 0.6, 0.2), 0.03));
  const double nan = std::nan("");
  EXPECT_FALSE(SegmentClearOfTerrain(block, Vec3(nan, 0.5, 1.0), Vec3(0.5, 0.5, 1.0), 0.03));
  EXPECT_FALSE(SegmentClearOfTerrain(block, Vec3(0.5, 0.5, 1.0), Vec3(0.5, 0.5, 1.0), nan));
  EXPECT_FALSE(SegmentClearOfTerrain(block, Vec3(1e300, 0.5, 1.0), Vec3(1e300, 0.5, 1.0), 0.03));
  // 1 m over 0.1 m cells: more than kMaxClearanceCells, although far above everything.
  EXPECT_FALSE(SegmentClearOfTerrain(block, Vec3(0.2, 0.5, 5.0), Vec3(1.2, 0.5, 5.0), 0.03));
  EXPECT_TRUE(SegmentClearOfTerrain(block, Vec3(0.2, 0.5, 5.0), Vec3(0.3, 0.5, 5.0), 0.03));
}

TEST_F(FootCollisionTest, BeyondTheGridTheBorderContinues) {
  // A slope along y only: clamping in x continues the same plane past the x edges.
  constexpr double kSlope = 0.2;
  const Heightfield ramp = FieldOf(
      11, 11, 0.1, Eigen::Vector2d::Zero(), [](double, double y) { return kSlope * y; },
      Interpolation::kSmooth);
  const Vec3 n = Vec3(0.0, -kSlope, 1.0).normalized();
  for (const double x : {1.0 + 3.0, -5.0, 1e9, -1e12}) {
    const Vec3 c = Vec3(x, 0.5, kSlope * 0.5) + 0.02 * n;
    const ContactSet contacts = CollideOne(ramp, c);
    ASSERT_EQ(contacts.count, 1) << "x = " << x;
    EXPECT_NEAR(contacts.contacts[0].depth, r() - 0.02, 1e-9);
    EXPECT_NEAR((contacts.contacts[0].n_W - n).norm(), 0.0, 1e-9);
  }
  // Past the far corner: level at the corner vertex's height.
  ContactSet contacts = CollideOne(ramp, Vec3(5.0, 5.0, kSlope * 1.0 + 0.02));
  ASSERT_EQ(contacts.count, 1);
  EXPECT_EQ(contacts.contacts[0].n_W, Vec3::UnitZ());
  EXPECT_NEAR(contacts.contacts[0].depth, r() - 0.02, 1e-12);

  // Blocky: a riser along x (step at y = 0.5) continues past the x edge; the far vertex row and
  // column are used by no cell (a blocky top is its low corner's height), so they must not show.
  const Heightfield ledge = FieldOf(
      11, 11, 0.1, Eigen::Vector2d::Zero(),
      [](double x, double y) { return x > 0.95 || y > 0.95 ? 0.5 : (y >= 0.5 - 1e-9 ? 0.1 : 0.0); },
      Interpolation::kBlocky);
  contacts = CollideOne(ledge, Vec3(3.0, 0.48, 0.05));
  ASSERT_EQ(contacts.count, 1);
  EXPECT_NEAR((contacts.contacts[0].n_W - Vec3(0.0, -1.0, 0.0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(contacts.contacts[0].depth, r() - 0.02, 1e-12);
  for (const Vec3& c : {Vec3(1.005, 0.7, 0.12), Vec3(2.5, 0.7, 0.12), Vec3(0.7, 1.005, 0.12),
                        Vec3(9.0, 9.0, 0.12)}) {
    contacts = CollideOne(ledge, c);
    ASSERT_EQ(contacts.count, 1) << c.transpose();
    EXPECT_EQ(contacts.contacts[0].n_W, Vec3::UnitZ());
    EXPECT_NEAR(contacts.contacts[0].depth, r() - 0.02, 1e-12);
  }
  // A non-finite foot gets no contact.
  EXPECT_EQ(CollideOne(ledge, Vec3(std::nan(""), 0.5, 0.0)).count, 0);
  EXPECT_EQ(CollideOne(ledge, Vec3(0.5, 0.5, -std::numeric_limits<double>::infinity())).count, 0);
}

TEST_F(FootCollisionTest, StandingRobotTouchesWithEachShank) {
  const Heightfield flat = FieldOf(
      40, 40, 0.1, Eigen::Vector2d(-2.0, -2.0), [](double, double) { return 0.0; },
      Interpolation::kSmooth);
  data_.q = NeutralConfiguration();
  data_.q.tail<kNumJoints>() = robots::AnymalCStandingPose();
  data_.v.setZero();
  ForwardKinematics(model_, &data_);
  double lowest = data_.p_WF[0].z();
  for (int l = 1; l < kNumLegs; ++l) lowest = std::min(lowest, data_.p_WF[l].z());
  data_.q[2] += r() - 0.002 - lowest;  // lowest foot 2 mm into the ground
  ForwardKinematics(model_, &data_);
  ContactSet contacts;
  CollideFeet(model_, flat, data_, &contacts);
  ASSERT_EQ(contacts.count, kNumLegs);
  for (int l = 0; l < kNumLegs; ++l) {
    EXPECT_EQ(contacts.contacts[l].leg, l);
    EXPECT_EQ(contacts.contacts[l].body, 1 + 3 * l + 2);
    EXPECT_NEAR(contacts.contacts[l].depth, r() - data_.p_WF[l].z(), 1e-12);
  }
}

TEST_F(FootCollisionTest, DoesNotAllocate) {
  terrains::GeneratorParams params;
  params.difficulty = 1.0;
  const Heightfield stairs = terrains::Generate(terrains::TerrainType::kStairsUp, params);
  const Heightfield rough = terrains::Generate(terrains::TerrainType::kRough, params);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> uxy(-1.0, 9.0), uz(-0.05, 0.05);
  ContactSet contacts;
  int found = 0;
  const testing::AllocationScope scope;
  for (int k = 0; k < 200; ++k) {
    for (int l = 0; l < kNumLegs; ++l) {
      const double x = uxy(rng), y = uxy(rng);
      data_.p_WF[l] = Vec3(x, y, stairs.Height(x, y) + uz(rng));
    }
    contacts.Clear();
    CollideFeet(model_, k % 2 == 0 ? stairs : rough, data_, &contacts);
    found += contacts.count;
  }
  EXPECT_EQ(scope.Count(), 0);
  EXPECT_GT(found, 0);
}

}  // namespace
}  // namespace springbok::engine
