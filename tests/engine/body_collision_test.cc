// Body-shape collision against the heightfield, checked on analytic cases: shapes lying on or
// sunk into flat and tilted ground, pushed into a step riser, a rotated box corner, near misses
// within the margin, culling without allocation, and invariants of
// every contact on random terrain; capsules also across a V-shaped valley and on random rough
// ground against a brute-force depth (no missed penetration), and without allocating.
#include "engine/body_collision.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "engine/foot_collision.h"
#include "engine/kinematics.h"
#include "robots/anymal_c.h"
#include "terrains/generators.h"
#include "tests/support/alloc_counter.h"

namespace springbok::engine {
namespace {

using terrains::Heightfield;
using terrains::Interpolation;

constexpr double kTol = 1e-6;

CollisionShape Capsule(double radius, double half_length, const Transform& X_BS) {
  CollisionShape s;
  s.type = CollisionShape::Type::kCapsule;
  s.radius = radius;
  s.half_length = half_length;
  s.X_BS = X_BS;
  return s;
}

CollisionShape Box(const Vec3& half_extents, const Transform& X_BS) {
  CollisionShape s;
  s.type = CollisionShape::Type::kBox;
  s.half_extents = half_extents;
  s.X_BS = X_BS;
  return s;
}

Transform Pose(const Mat3& R, const Vec3& p) { return {R, p}; }

// The ANYmal C with only the given shapes, all on the base (body 0).
Model ModelWith(const std::vector<CollisionShape>& shapes) {
  Model model = robots::AnymalC();
  model.collision_shapes = shapes;
  return model;
}

// A square grid of n x n vertices with spacing cs centred near the origin, heights z(x, y).
template <typename HeightFn>
Heightfield Grid(int n, double cs, HeightFn z, Interpolation mode) {
  const Eigen::Vector2d origin(-0.5 * (n - 1) * cs, -0.5 * (n - 1) * cs);
  std::vector<double> heights(static_cast<std::size_t>(n) * n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) heights[j * n + i] = z(origin.x() + i * cs, origin.y() + j * cs);
  }
  return Heightfield(n, n, cs, origin, std::move(heights), mode);
}

Heightfield Flat(double cs, Interpolation mode) {
  return Grid(
      static_cast<int>(std::lround(4.0 / cs)) + 1, cs, [](double, double) { return 0.0; }, mode);
}

// Runs CollideBodies with the base at X_WB (the shapes' poses are X_WB * X_BS).
ContactSet Collide(const Model& model, const Heightfield& terrain, const Transform& X_WB) {
  Data data(model);
  data.X_WB[0] = X_WB;
  ContactSet contacts;
  CollideBodies(model, terrain, data, &contacts);
  return contacts;
}

Mat3 RotY(double a) { return AxisAngle(Vec3::UnitY(), a); }
Mat3 RotX(double a) { return AxisAngle(Vec3::UnitX(), a); }

// The 8 corners of a box shape at pose X_WS, in W.
std::vector<Vec3> Corners(const Vec3& half, const Transform& X_WS) {
  std::vector<Vec3> out;
  for (int k = 0; k < 8; ++k) {
    const Vec3 s((k & 1) ? 1.0 : -1.0, (k & 2) ? 1.0 : -1.0, (k & 4) ? 1.0 : -1.0);
    out.push_back(X_WS.ActPoint(s.cwiseProduct(half)));
  }
  return out;
}

double DistanceToNearest(const Vec3& p, const std::vector<Vec3>& points) {
  double best = 1e30;
  for (const Vec3& q : points) best = std::min(best, (p - q).norm());
  return best;
}

// On level terrain a capsule's contacts come from its two ends without the scan along it. They
// must be the general scan's: the same level ground with one far corner vertex raised 1 mm (so
// the terrain is no longer level and the scan runs) gives the same contacts, for 500 capsules of
// random pose, length and radius within reach of the ground (sunk, grazing, tilted up to upright).
TEST(BodyCollisionTest, CapsuleOnLevelGroundGetsTheScansContacts) {
  const Heightfield level = Flat(0.1, Interpolation::kSmooth);
  const int n = level.nx();
  const Heightfield bumped = Grid(
      n, 0.1, [&](double x, double y) { return x > 1.95 && y > 1.95 ? 1e-3 : 0.0; },
      Interpolation::kSmooth);
  ASSERT_EQ(level.min_height(), level.max_height());
  ASSERT_NE(bumped.min_height(), bumped.max_height());
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int with_contacts = 0, two_contacts = 0;
  for (int k = 0; k < 500; ++k) {
    const double radius = 0.015 + 0.03 * (0.5 + 0.5 * u(rng));
    const double half_length = 0.05 + 0.1 * (0.5 + 0.5 * u(rng));
    Model model = ModelWith({Capsule(radius, half_length, Transform::Identity())});
    // The poses below span +-2.5 cm about touching: a 2 cm margin gives both ends contacts often
    // enough for the counts at the end to mean something, whatever the default margin.
    model.options.contact_margin = 0.02;
    const Mat3 R = AxisAngle(Vec3(u(rng), u(rng), u(rng)).normalized(), 3.2 * u(rng));
    const double lowest = half_length * std::abs(R(2, 2)) + radius;  // of the axis's lower end
    const Vec3 p(0.5 * u(rng), 0.5 * u(rng), lowest + 0.025 * u(rng));
    const ContactSet a = Collide(model, level, Pose(R, p));
    const ContactSet b = Collide(model, bumped, Pose(R, p));
    ASSERT_EQ(a.count, b.count) << "capsule " << k;
    with_contacts += a.count > 0;
    two_contacts += a.count > 1;
    for (int c = 0; c < a.count; ++c) {
      SCOPED_TRACE(::testing::Message() << "capsule " << k << " contact " << c);
      EXPECT_NEAR(a.contacts[c].depth, b.contacts[c].depth, 1e-12);
      EXPECT_LT((a.contacts[c].p_W - b.contacts[c].p_W).norm(), 1e-12);
      EXPECT_LT((a.contacts[c].n_W - b.contacts[c].n_W).norm(), 1e-12);
    }
  }
  EXPECT_GT(with_contacts, 250);
  EXPECT_GT(two_contacts, 20);  // nearly level ones rest on both ends
}

TEST(BodyCollisionTest, CapsuleLyingOnFlatSmoothGroundSunkOneCentimetre) {
  const double r = 0.04, hl = 0.15, sink = 0.01;
  // Axis along world x, centre off the grid lines.
  const Model model = ModelWith({Capsule(r, hl, Pose(RotY(M_PI / 2), Vec3::Zero()))});
  const ContactSet cs = Collide(model, Flat(0.1, Interpolation::kSmooth),
                                Pose(Mat3::Identity(), Vec3(0.013, 0.027, r - sink)));
  ASSERT_GE(cs.count, 2);
  double x_min = 1e30, x_max = -1e30;
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    EXPECT_EQ(c.shape, 0);
    EXPECT_EQ(c.body, 0);
    EXPECT_EQ(c.leg, -1);
    EXPECT_NEAR((c.n_W - Vec3::UnitZ()).norm(), 0.0, kTol);
    EXPECT_NEAR(c.depth, sink, kTol);
    EXPECT_NEAR(c.p_W.z(), -sink, kTol);  // the capsule's lowest line
    EXPECT_NEAR(c.p_W.y(), 0.027, kTol);
    x_min = std::min(x_min, c.p_W.x());
    x_max = std::max(x_max, c.p_W.x());
  }
  // Both ends carry a contact, so the capsule cannot roll about y.
  EXPECT_NEAR(x_min, 0.013 - hl, kTol);
  EXPECT_NEAR(x_max, 0.013 + hl, kTol);
}

// A yawed box sunk 5 mm into flat ground, on small smooth cells, one large smooth cell and
// blocky cells: its four bottom corners, each at depth 5 mm.
class BoxRestingTest : public ::testing::TestWithParam<std::tuple<double, Interpolation>> {};

TEST_P(BoxRestingTest, GetsItsFourBottomCornersAtTheSinkDepth) {
  const auto [cell_size, mode] = GetParam();
  const Vec3 half(0.25, 0.12, 0.08);
  const double sink = 0.005;
  const Model model = ModelWith({Box(half, Transform::Identity())});
  const Transform X_WB = Pose(AxisAngle(Vec3::UnitZ(), 0.3), Vec3(0.031, -0.017, half.z() - sink));
  const ContactSet cs = Collide(model, Flat(cell_size, mode), X_WB);
  ASSERT_EQ(cs.count, kMaxContactsPerShape);
  const std::vector<Vec3> corners = Corners(half, X_WB);
  std::vector<Vec3> bottom(corners.begin(), corners.begin() + 4);  // z = -half.z corners
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    EXPECT_NEAR((c.n_W - Vec3::UnitZ()).norm(), 0.0, kTol);
    EXPECT_NEAR(c.depth, sink, kTol);
    EXPECT_NEAR(DistanceToNearest(c.p_W, bottom), 0.0, kTol);
    for (int m = 0; m < k; ++m) EXPECT_GT((c.p_W - cs.contacts[m].p_W).norm(), 0.1);
  }
}

INSTANTIATE_TEST_SUITE_P(CellSizesAndModes, BoxRestingTest,
                         ::testing::Values(std::make_tuple(0.05, Interpolation::kSmooth),
                                           std::make_tuple(2.0, Interpolation::kSmooth),
                                           std::make_tuple(0.05, Interpolation::kBlocky)));

// A stepping stone: blocky cells of 0.1 m, a stone 0.3 m high over [x0, x1] x [y0, y1] (on cell
// lines), the rest 0.5 m lower.
Heightfield Stone(double x0, double x1, double y0, double y1) {
  return Grid(
      41, 0.1,
      [=](double x, double y) {
        const double e = 1e-9;
        return x >= x0 - e && x < x1 - e && y >= y0 - e && y < y1 - e ? 0.3 : -0.2;
      },
      Interpolation::kBlocky);
}

// The base box falling at 1.4 m/s and rolling at 2.4 rad/s onto stepping stones (seed 3, difficulty
// 1), its bottom face resting on the stones' top edges along y = 1.8 from x = 5.99 to 7.05 at gaps
// of 2e-5 m or less (as the position correction leaves a resting face), the state traced in the
// spread stress test. Taken for gaps like the speculative candidates centimetres off the edges
// (its margin here: 4.1 cm), those spanned the larger polygon, the line was held at one end only
// and the box rotated about it 1.7 cm into the stones within two steps. The touching contacts must
// hold both ends of the line.
TEST(BodyCollisionTest, BoxFaceTouchingStoneEdgesIsHeldAtBothEndsOfTheLine) {
  terrains::GeneratorParams params;
  params.difficulty = 1.0;
  params.seed = 3;
  const Heightfield stones = terrains::Generate(terrains::TerrainType::kSteppingStones, params);
  const Model model = ModelWith({robots::AnymalC().collision_shapes[0]});
  ASSERT_EQ(model.collision_shapes[0].type, CollisionShape::Type::kBox);
  Data data(model);
  data.X_WB[0] = Pose(Eigen::Quaterniond(0.97773330078401255, -0.19741858791475106,
                                         0.014090595198520933, 0.06974918501815347)
                          .normalized()
                          .toRotationMatrix(),
                      Vec3(6.5126681372205564, 1.8911492891852744, 0.059291719704294241));
  data.v_body[0].lin = Vec3(-0.34746474448778225, 0.37830166410888671, -1.3035077194053823);
  data.v_body[0].ang = Vec3(-0.5477280316084403, -2.3323535041148631, -0.66039959126682346);
  ContactSet cs;
  CollideBodies(model, stones, data, &cs);
  double touching_lo = 1e30, touching_hi = -1e30;  // along the edge y = 1.8
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    std::printf("box face touching stone edges: p (%.4f, %.4f, %.4f) depth %.5f\n", c.p_W.x(),
                c.p_W.y(), c.p_W.z(), c.depth);
    if (!(c.depth > -1e-4) || std::abs(c.p_W.y() - 1.8) > 1e-3) continue;
    touching_lo = std::min(touching_lo, c.p_W.x());
    touching_hi = std::max(touching_hi, c.p_W.x());
  }
  EXPECT_LT(touching_lo, 6.0);
  EXPECT_GT(touching_hi, 7.04);
}

// A level box resting across a ridge of smooth ground (one row of vertices 5 cm up, the rest at
// 0: slopes of +-0.5 across it), the ridge line 2 mm into its bottom face. Its corners and the
// samples along its edges are all beyond the margin (the nearest, 2 cm beside the ridge, 7 mm off
// the slope), so only the ridge line, a feature of the terrain tested against the box, holds it:
// contacts on the ridge inside the face, 2 mm deep, along the face's normal (up).
TEST(BodyCollisionTest, BoxOnASmoothRidgeIsHeldAlongTheRidge) {
  const Heightfield ridge = Grid(
      41, 0.1, [](double, double y) { return std::abs(y) < 1e-9 ? 0.05 : 0.0; },
      Interpolation::kSmooth);
  const Vec3 half(0.3, 0.2, 0.05);
  const Vec3 centre(0.03, 0.02, 0.05 - 0.002 + half.z());
  const ContactSet cs =
      Collide(ModelWith({Box(half, Transform::Identity())}), ridge, Pose(Mat3::Identity(), centre));
  int on_ridge = 0;
  double x_lo = 1e30, x_hi = -1e30;
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    std::printf("box on a smooth ridge: p (%.4f, %.4f, %.4f) n (%.3f, %.3f, %.3f) depth %.5f\n",
                c.p_W.x(), c.p_W.y(), c.p_W.z(), c.n_W.x(), c.n_W.y(), c.n_W.z(), c.depth);
    EXPECT_NEAR(c.p_W.y(), 0.0, kTol);
    EXPECT_NEAR(c.depth, 0.002, kTol);
    EXPECT_NEAR((c.n_W - Vec3::UnitZ()).norm(), 0.0, kTol);
    ++on_ridge;
    x_lo = std::min(x_lo, c.p_W.x());
    x_hi = std::max(x_hi, c.p_W.x());
  }
  EXPECT_GE(on_ridge, 2);
  // The line is held at both ends of the face (x from -0.27 to 0.33).
  EXPECT_LT(x_lo, centre.x() - half.x() + 0.05);
  EXPECT_GT(x_hi, centre.x() + half.x() - 0.05);
}

// A level box lowered 1 cm onto a stone smaller than its bottom face, under its middle: no box
// corner or edge reaches the stone, only the stone's top edges poke into the bottom face. Its
// contacts are the stone's four top corners, 1 cm deep, normal up.
TEST(BodyCollisionTest, StoneUnderTheBoxBottomGetsItsCorners) {
  const Vec3 half(0.5, 0.15, 0.08);
  const double sink = 0.01;
  const Model model = ModelWith({Box(half, Transform::Identity())});
  const ContactSet cs = Collide(model, Stone(-0.1, 0.1, -0.1, 0.1),
                                Pose(Mat3::Identity(), Vec3(0.013, 0.021, 0.3 + half.z() - sink)));
  ASSERT_EQ(cs.count, 4);
  const std::vector<Vec3> stone_corners = {Vec3(-0.1, -0.1, 0.3 - sink),
                                           Vec3(0.1, -0.1, 0.3 - sink), Vec3(-0.1, 0.1, 0.3 - sink),
                                           Vec3(0.1, 0.1, 0.3 - sink)};
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    EXPECT_NEAR((c.n_W - Vec3::UnitZ()).norm(), 0.0, kTol);
    EXPECT_NEAR(c.depth, sink, kTol);
    // The robot's point: on the box's bottom face, above a stone corner.
    EXPECT_NEAR(DistanceToNearest(c.p_W, stone_corners), 0.0, kTol);
  }
}

// A level box 1 cm into a stone whose edge (x = 0.1) crosses under its bottom face, 12.5 cm of
// the box over the stone and the rest over the gap (its edge samples 2.5 cm from the stone's wall
// on either side): contacts 1 cm deep with normal up,
// among them the two points where the stone's edge leaves the bottom face (y = +-half.y).
TEST(BodyCollisionTest, BoxOverSteppingStoneEdgeGetsContactsOnTheEdge) {
  const Vec3 half(0.5, 0.15, 0.08);
  const double sink = 0.01, cy = 0.021;
  const Model model = ModelWith({Box(half, Transform::Identity())});
  const ContactSet cs =
      Collide(model, Stone(-1.5, 0.1, -1.5, 1.5),
              Pose(Mat3::Identity(), Vec3(-0.025 + half.x(), cy, 0.3 + half.z() - sink)));
  ASSERT_GE(cs.count, 3);
  int on_edge = 0;
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    EXPECT_NEAR((c.n_W - Vec3::UnitZ()).norm(), 0.0, kTol);
    EXPECT_NEAR(c.depth, sink, kTol);
    EXPECT_LE(c.p_W.x(), 0.1 + kTol);  // over the stone
    if (std::abs(c.p_W.x() - 0.1) < kTol && std::abs(std::abs(c.p_W.y() - cy) - half.y()) < kTol) {
      ++on_edge;
    }
  }
  EXPECT_EQ(on_edge, 2);
}

// A blocky step: cells at x >= 0 are 0.2 m high, the rest at 0. Shapes pushed 1 cm into the
// riser (at x = 0), clear of the lower floor.
Heightfield Step() {
  return Grid(
      41, 0.1, [](double x, double) { return x >= -1e-9 ? 0.2 : 0.0; }, Interpolation::kBlocky);
}

void ExpectRiserContacts(const ContactSet& cs, double push, int min_count) {
  ASSERT_GE(cs.count, min_count);
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    EXPECT_NEAR((c.n_W - Vec3(-1.0, 0.0, 0.0)).norm(), 0.0, kTol);  // away from the step
    EXPECT_NEAR(c.depth, push, kTol);
    EXPECT_NEAR(c.p_W.x(), push, kTol);
  }
}

TEST(BodyCollisionTest, CapsulePushedIntoBlockyRiserGetsHorizontalNormal) {
  const double r = 0.04, hl = 0.12, push = 0.01;
  // Axis along world y; centre 0.1 m up (the lower floor is 6 cm below the capsule).
  const Model model = ModelWith({Capsule(r, hl, Pose(RotX(M_PI / 2), Vec3::Zero()))});
  ExpectRiserContacts(Collide(model, Step(), Pose(Mat3::Identity(), Vec3(push - r, 0.033, 0.1))),
                      push, 2);
}

TEST(BodyCollisionTest, BoxPushedIntoBlockyRiserGetsHorizontalNormal) {
  const Vec3 half(0.05, 0.13, 0.04);
  const double push = 0.01;
  const Model model = ModelWith({Box(half, Transform::Identity())});
  ExpectRiserContacts(
      Collide(model, Step(), Pose(Mat3::Identity(), Vec3(push - half.x(), 0.033, 0.1))), push, 3);
}

// A box pitched 50 degrees nose-up (a base climbing stairs) with its back-bottom edge over the
// step's edge (x = 0, z = 0.2, the higher tread at x > 0): the edge is 5 mm past the back face
// and 15 mm past the bottom face, and the corner line below it is inside the tread with its
// nearest way out sideways through the riser. The least overlap on the box's axes, the box's
// back face, separates the box from the tread: contacts on the edge, normal the back face's
// inward normal (up and forward), depth 5 mm. (With a 75-degree cone around the edge's outward
// bisector the box got no contact at all here and sank.)
TEST(BodyCollisionTest, BoxPitchedOnATreadEdgeIsPushedOutThroughItsBackFace) {
  const Vec3 half(0.3, 0.13, 0.1);
  const double d_back = 0.005, d_bottom = 0.015, cy = 0.017;
  const Mat3 R = RotY(-50.0 * M_PI / 180.0);
  const Vec3 edge_S(-half.x() + d_back, 0.0, -half.z() + d_bottom);  // the edge's point, box frame
  const Vec3 centre = Vec3(0.0, cy, 0.2) - R * edge_S;
  const Model model = ModelWith({Box(half, Transform::Identity())});
  const ContactSet cs = Collide(model, Step(), Pose(R, centre));
  // The corner line is inside the tread, nearer the riser than the top.
  const Vec3 corner = centre + R * Vec3(-half.x(), 0.0, -half.z());
  ASSERT_GT(corner.x(), 0.0);
  ASSERT_LT(corner.x(), 0.2 - corner.z());
  const Vec3 n_back = R.col(0);  // the back face's inward normal
  ASSERT_GE(cs.count, 2);
  int on_edge = 0;
  double y_lo = 1e30, y_hi = -1e30;
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    EXPECT_GE(c.n_W.z(), 0.0);
    if ((c.n_W - n_back).norm() < kTol && std::abs(c.depth - d_back) < kTol) {
      // The robot's point, on the back face, over the edge.
      EXPECT_NEAR(c.p_W.x() + d_back * n_back.x(), 0.0, kTol);
      EXPECT_NEAR(c.p_W.z() + d_back * n_back.z(), 0.2, kTol);
      EXPECT_LE(std::abs(c.p_W.y() - cy), half.y() + kTol);
      y_lo = std::min(y_lo, c.p_W.y());
      y_hi = std::max(y_hi, c.p_W.y());
      ++on_edge;
    }
    EXPECT_LE(c.depth, d_bottom + kTol);
  }
  ASSERT_GE(on_edge, 2);
  // They span the box's width (where the edge leaves the back face).
  EXPECT_NEAR(y_lo, cy - half.y(), kTol);
  EXPECT_NEAR(y_hi, cy + half.y(), kTol);
}

// A capsule's pose from its segment's end points a and b (its axis z from a to b).
Transform CapsulePose(const Vec3& a, const Vec3& b) {
  const Vec3 z = (b - a).normalized();
  const Vec3 x = z.cross(std::abs(z.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY()).normalized();
  Mat3 R;
  R << x, z.cross(x), z;
  return Pose(R, 0.5 * (a + b));
}

// A shank capsule (ANYmal C's, r = 1.8 cm) over the convex corner of a step in the pyramid of
// stairs_down (seed 3, difficulty 1), the pose traced in the stress test: its segment has two
// local minima 1-2 cm apart, one on the step's edge along y (normal about (0.8, 0, 0.6)), one on
// its edge along x (about (0, -0.93, 0.37)). Both are contacts: with points within 2 cm along the
// segment merged whatever their normals, only the second was kept, the shank slid off the first
// edge into the corner and sank 3.2 cm (axis inside the step, its normal flipping each step).
TEST(BodyCollisionTest, CapsuleOverAStepCornerGetsBothEdges) {
  terrains::GeneratorParams params;
  params.difficulty = 1.0;
  params.seed = 3;
  const Heightfield stairs = terrains::Generate(terrains::TerrainType::kStairsDown, params);
  const Vec3 a(2.474092612, 5.561578989, -1.465418015), b(2.323207908, 5.630206056, -1.291854966);
  const Model model = ModelWith({Capsule(0.018, 0.5 * (b - a).norm(), Transform::Identity())});
  const ContactSet cs = Collide(model, stairs, CapsulePose(a, b));
  bool along_y_edge = false, along_x_edge = false;
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    std::printf("capsule over a step corner: contact n (%.3f, %.3f, %.3f) depth %.4f\n", c.n_W.x(),
                c.n_W.y(), c.n_W.z(), c.depth);
    along_y_edge = along_y_edge || (c.n_W.x() > 0.5 && c.n_W.z() > 0.3 && c.depth > 0.0);
    along_x_edge = along_x_edge || (c.n_W.y() < -0.5 && c.n_W.z() > 0.3 && c.depth > 0.0);
  }
  EXPECT_TRUE(along_y_edge);
  EXPECT_TRUE(along_x_edge);
}

// A shank capsule (r = 1.75 cm) lying nearly parallel along a stepping stone's vertical wall
// (x = 0.1, normal +x), the geometry traced in the spread stress test on stepping stones: it
// touches the wall at its upper end and runs 6 cm past the wall's corner (y = 0.1), the gap
// growing by 0.4 mm to the corner. The gap falls monotonically towards the upper end, so the scan
// has no interior minimum and the lower end's nearest feature, the corner edge, faces away from
// the capsule: its one contact was the upper end, the shank (knee at 26-30 rad/s) rotated about
// it and swept 2.2 cm into the wall at the corner within the step. The line contact's far end,
// where the segment leaves the wall's region, must be a contact too, at the gap there.
TEST(BodyCollisionTest, CapsuleAlongAStoneWallPastItsCornerIsSupportedAtTheCorner) {
  const double r = 0.0175, wall = 0.1, corner = 0.1;
  const Vec3 a(wall + r + 0.0005, corner + 0.06, 0.0);  // past the corner, lower end
  const Vec3 b(wall + r, corner - 0.18, 0.014);         // on the wall, touching
  const Model model = ModelWith({Capsule(r, 0.5 * (b - a).norm(), Transform::Identity())});
  const ContactSet cs = Collide(model, Stone(-0.5, wall, -0.5, corner), CapsulePose(a, b));
  // The gap along the wall: linear from 0 at b to 0.5 mm at a (the capsule's axis offset).
  const double corner_gap = 0.0005 * (corner - b.y()) / (a.y() - b.y());
  bool at_upper_end = false, at_corner = false;
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    std::printf(
        "capsule along a stone wall: p (%.4f, %.4f, %.4f) n (%.3f, %.3f, %.3f) depth %.5f\n",
        c.p_W.x(), c.p_W.y(), c.p_W.z(), c.n_W.x(), c.n_W.y(), c.n_W.z(), c.depth);
    if ((c.n_W - Vec3::UnitX()).norm() > kTol) continue;
    at_upper_end = at_upper_end || (std::abs(c.p_W.y() - b.y()) < 1e-3 && std::abs(c.depth) < kTol);
    if (std::abs(c.p_W.y() - corner) < 1e-3) {
      at_corner = true;
      EXPECT_NEAR(c.p_W.x(), wall + corner_gap, 1e-5);  // the capsule's point
      EXPECT_NEAR(c.depth, -corner_gap, 1e-5);
    }
  }
  EXPECT_TRUE(at_upper_end);
  EXPECT_TRUE(at_corner);
}

// Shank capsules (r = 1.75 cm) rising over a block's top edge along y (x = const) right beside a
// top edge along x, the poses traced in the spread stress test: on stepping stones (seed 3,
// difficulty 1) in the pit beside a stone, over the edge x = 3.0 next to the pit's wall y = 3.6,
// and on obstacles past a block's corner (x = 5.0, y = 4.1). One sample interval holds two local
// minima of the gap, one on each edge, with the crease where the nearer edge changes between
// them. On the stones the refinement converged to the shallow one (0.9 cm against 0.2 cm) and
// the shank sank 1.6 cm into the other edge within two steps; on the obstacles the minimum on
// the x = 5.0 edge lay in the next interval, whose ends' slopes and cubic interpolant showed no
// minimum (the crease hides it), and the shank, at 22 rad/s, sank 1.4 cm into that edge. The
// contacts must hold the y-direction edge's least gap (brute force over 20001 points of the
// segment, those whose nearest feature is that edge: normal in the xz plane, tilted).
TEST(BodyCollisionTest, CapsuleOverABlockEdgeBesideAnotherEdgeGetsBothMinima) {
  struct Traced {
    terrains::TerrainType type;
    Vec3 a, b;
  };
  const Traced traced[] = {
      {terrains::TerrainType::kSteppingStones,
       Vec3(2.9042409427720246, 3.6373226711186852, -0.03848152397627063),
       Vec3(3.1037149630159027, 3.603308030556013, 0.090565442183872025)},
      {terrains::TerrainType::kObstacles,
       Vec3(5.1186763725332725, 4.1318830270547346, -0.065001461003225777),
       Vec3(4.9281245324021512, 4.1051622999222745, 0.078441904002465854)},
  };
  const double r = 0.0175;
  for (const Traced& tr : traced) {
    terrains::GeneratorParams params;
    params.difficulty = 1.0;
    params.seed = 3;
    const Heightfield terrain = terrains::Generate(tr.type, params);
    const auto on_edge = [](const Vec3& n) {
      return std::abs(n.x()) > 0.3 && std::abs(n.y()) < 1e-9 && n.z() > 0.3;
    };
    double edge_gap = 1e30;
    for (int k = 0; k <= 20000; ++k) {
      const TerrainProximity prox =
          NearestTerrainPoint(terrain, tr.a + (k / 20000.0) * (tr.b - tr.a), 0.1);
      if (on_edge(prox.n_W)) edge_gap = std::min(edge_gap, prox.distance - r);
    }
    ASSERT_LT(edge_gap, 0.003) << terrains::TerrainTypeName(tr.type);
    const Model model = ModelWith({Capsule(r, 0.5 * (tr.b - tr.a).norm(), Transform::Identity())});
    const ContactSet cs = Collide(model, terrain, CapsulePose(tr.a, tr.b));
    double edge_depth = -1e30;
    for (int k = 0; k < cs.count; ++k) {
      if (on_edge(cs.contacts[k].n_W)) edge_depth = std::max(edge_depth, cs.contacts[k].depth);
    }
    std::printf("capsule over a block edge (%s): edge gap %.5f m, its contact's depth %.5f m\n",
                std::string(terrains::TerrainTypeName(tr.type)).c_str(), edge_gap, edge_depth);
    EXPECT_NEAR(edge_depth, -edge_gap, 1e-6) << terrains::TerrainTypeName(tr.type);
  }
}

// The base box rolled ~16 degrees lying across the top edges (y = 0.3) of three stepping stones,
// [-0.6, -0.3], [0, 0.3] and [0.6, 0.9] in x (blocky, 1 m pits), the pose traced in the stress
// test on stepping stones: the edges poke 1-1.3 cm into its bottom face along their whole length
// under it, from x = -0.39 to 0.66, and its far side is clear of the stones. The contacts must
// support both ends of that line. In the traced step (falling at 1.1 m/s, rolling at 6.4 rad/s)
// the speculative margin, 5.6 cm, also took in points of the stones' vertical corner edges at its
// boundary, and chosen by area alone those gaps won: the far end was left unsupported and sank
// 2 cm within two steps. Which boundary points count depends on rounding, so this test holds the
// property at the traced pose with the plain margin; the spread stress test caught the failure.
TEST(BodyCollisionTest, BoxAcrossStoneEdgesIsSupportedAtBothEnds) {
  const Heightfield stones = Grid(
      41, 0.1,
      [](double x, double y) {
        const double e = 1e-9;
        const bool in_x = (x >= -0.6 - e && x < -0.3 - e) || (x >= -e && x < 0.3 - e) ||
                          (x >= 0.6 - e && x < 0.9 - e);
        return in_x && y >= -e && y < 0.3 - e ? 0.0 : -1.0;
      },
      Interpolation::kBlocky);
  const Model anymal = robots::AnymalC();
  const CollisionShape base_box = anymal.collision_shapes[0];
  ASSERT_EQ(base_box.type, CollisionShape::Type::kBox);
  const Model model = ModelWith({base_box});
  const Mat3 R =
      Eigen::Quaterniond(0.98990, -0.14154, -0.00256, -0.00767).normalized().toRotationMatrix();
  const ContactSet cs = Collide(model, stones, Pose(R, Vec3(0.13598, 0.35600, 0.06514)));
  double near_end = 0.0, far_end = 0.0;  // deepest contact at either end of the overlap
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    EXPECT_GE(c.n_W.z(), -1e-9);
    if (c.p_W.x() < -0.3) near_end = std::max(near_end, c.depth);
    if (c.p_W.x() > 0.55) far_end = std::max(far_end, c.depth);
  }
  std::printf("box across stone edges: deepest contact %.4f m at the near end, %.4f m at the far\n",
              near_end, far_end);
  EXPECT_GT(near_end, 0.01);
  EXPECT_GT(far_end, 0.005);
}

// The base box (ANYmal C's) rolled ~48 degrees and yawed ~19 degrees against a 0.2368 m block
// over [0, 0.2] x [0, 0.2] (blocky, the ground 0.3 m lower, out of reach): its upper edge crosses
// the block's wall y = 0 at an angle, 0.3-1.4 cm inside (the pose traced in the stress test on
// obstacles, engine/body_collision.h). The box gets a contact with the block, and moving the box
// by that contact's depth along its normal clears the block: no sampled point of the box is then
// inside it (beyond 0.1 mm). Before the edge-edge axes it got no contact at all.
TEST(BodyCollisionTest, BoxEdgeAcrossAColumnWallIsPushedOut) {
  const Vec3 half(0.5245, 0.1425, 0.09);
  const Model model = ModelWith({Box(half, Transform::Identity())});
  const Heightfield block = Grid(
      41, 0.1,
      [](double x, double y) {
        const double e = 1e-9;
        return x >= -e && x < 0.2 - e && y >= -e && y < 0.2 - e ? 0.2368 : -0.3;
      },
      Interpolation::kBlocky);
  const Mat3 R = Eigen::Quaterniond(0.88207697576374722, -0.41718470366327198, 0.20196311827262556,
                                    -0.084309137787473787)
                     .normalized()
                     .toRotationMatrix();
  const Vec3 centre(3.4039295420183513 - 3.1, 2.4422489188916585 - 2.7, 0.14533323359096981);
  const auto inside_block = [](const Vec3& p) {
    return p.x() > 1e-4 && p.x() < 0.2 - 1e-4 && p.y() > 1e-4 && p.y() < 0.2 - 1e-4 &&
           p.z() < 0.2368 - 1e-4;
  };
  const auto box_points_inside = [&](const Vec3& c) {
    int n = 0;
    for (int a = 0; a <= 120; ++a) {
      for (int b = 0; b <= 40; ++b) {
        for (int k = 0; k <= 20; ++k) {
          const Vec3 s(half.x() * (a / 60.0 - 1.0), half.y() * (b / 20.0 - 1.0),
                       half.z() * (k / 10.0 - 1.0));
          n += inside_block(c + R * s) ? 1 : 0;
        }
      }
    }
    return n;
  };
  ASSERT_GT(box_points_inside(centre), 0);  // the box does overlap the block
  const ContactSet cs = Collide(model, block, Pose(R, centre));
  int deepest = -1;
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    EXPECT_GE(c.n_W.z(), -1e-9);
    if (deepest < 0 || c.depth > cs.contacts[deepest].depth) deepest = k;
  }
  ASSERT_GE(deepest, 0);
  const Contact& c = cs.contacts[deepest];
  EXPECT_GT(c.depth, 0.003);
  EXPECT_LT(c.depth, 0.03);
  EXPECT_EQ(box_points_inside(centre + c.depth * c.n_W), 0)
      << "depth " << c.depth << " n " << c.n_W.transpose();
}

TEST(BodyCollisionTest, ShapesHighAboveTheTerrainAreCulledWithoutAllocating) {
  // A 0.5 m pillar beside the shapes must not count: the cull looks under the footprint only.
  const Heightfield terrain = Grid(
      41, 0.1, [](double x, double) { return x > 0.45 && x < 0.65 ? 0.5 : 0.0; },
      Interpolation::kBlocky);
  const Model model = ModelWith({Capsule(0.04, 0.15, Pose(RotY(M_PI / 2), Vec3(0.0, 0.1, 0.0))),
                                 Box(Vec3(0.25, 0.12, 0.08), Transform::Identity())});
  Data data(model);
  data.X_WB[0] = Pose(Mat3::Identity(), Vec3(0.0, 0.0, 0.3));
  ContactSet contacts;
  testing::AllocationScope scope;
  CollideBodies(model, terrain, data, &contacts);
  EXPECT_EQ(scope.Count(), 0);
  EXPECT_EQ(contacts.count, 0);
  // The same shapes lowered onto the ground do collide (the culled call was not vacuous).
  data.X_WB[0].p.z() = 0.079;
  CollideBodies(model, terrain, data, &contacts);
  EXPECT_GT(contacts.count, 0);
}

// A fast capsule's scan samples within its margin are contact candidates (CollideCapsule): a 1 m
// capsule lying 2.5 cm above a wavy grid of 1 cm cells, falling at 10 m/s (margin 8 cm), has 199
// inner samples within it. The candidate buffer keeps the first kMaxFastSamples; before that cap
// the samples ran past it (AddressSanitizer: stack-buffer-overflow in CollideCapsule).
TEST(BodyCollisionTest, FastLongCapsuleOnAFineGridGetsWellFormedGapContacts) {
  const Heightfield terrain = Grid(
      301, 0.01, [](double x, double y) { return 0.005 * std::sin(37.0 * x) * std::cos(23.0 * y); },
      Interpolation::kSmooth);
  const Model model = ModelWith({Capsule(0.02, 0.5, Pose(RotY(M_PI / 2), Vec3::Zero()))});
  Data data(model);
  data.X_WB[0] = Pose(Mat3::Identity(), Vec3(0.0, 0.0, 0.045));
  data.v_body[0].lin = Vec3(0.0, 0.0, -10.0);
  data.v_body[0].ang.setZero();
  const double margin = ShapeMargin(model, 10.0);
  ASSERT_GT(margin - model.options.contact_margin, 0.02);  // fast: travel beyond the radius
  ContactSet contacts;
  contacts.Clear();
  testing::AllocationScope scope;
  CollideBodies(model, terrain, data, &contacts);
  EXPECT_EQ(scope.Count(), 0);
  ASSERT_GT(contacts.count, 0);
  EXPECT_LE(contacts.count, kMaxContactsPerShape);
  for (int k = 0; k < contacts.count; ++k) {
    const Contact& c = contacts.contacts[k];
    // Gaps only: the capsule's lowest point is 2.5 cm above the ground, which reaches 5 mm.
    EXPECT_LT(c.depth, -0.019);
    EXPECT_GT(c.depth, -margin);
    EXPECT_NEAR(c.n_W.norm(), 1.0, 1e-12);
  }
}

TEST(BodyCollisionTest, TiltedPlaneGivesThePlaneNormalAndDepth) {
  const double a = 0.2, b = -0.1, sink = 0.004;
  // z = a x + b y: bilinear cells of a linear field are exact planes.
  const Heightfield terrain = Grid(
      41, 0.1, [&](double x, double y) { return a * x + b * y; }, Interpolation::kSmooth);
  const Vec3 n = Vec3(-a, -b, 1.0).normalized();
  const Vec3 p0(0.03, 0.04, a * 0.03 + b * 0.04);  // a point on the plane
  // Shape z axis along the normal: the box's bottom face and (after the x rotation) the capsule's
  // axis are parallel to the plane.
  const Mat3 R_n = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), n).toRotationMatrix();
  const double r = 0.04;
  const Vec3 half(0.2, 0.1, 0.05);
  for (const CollisionShape& shape :
       {Capsule(r, 0.15, Pose(RotX(M_PI / 2), Vec3::Zero())), Box(half, Transform::Identity())}) {
    const double offset = shape.type == CollisionShape::Type::kBox ? half.z() : r;
    const ContactSet cs = Collide(ModelWith({shape}), terrain, Pose(R_n, p0 + (offset - sink) * n));
    ASSERT_GE(cs.count, 2);
    for (int k = 0; k < cs.count; ++k) {
      EXPECT_NEAR((cs.contacts[k].n_W - n).norm(), 0.0, kTol);
      EXPECT_NEAR(cs.contacts[k].depth, sink, kTol);
    }
  }
}

TEST(BodyCollisionTest, RotatedBoxCornerDepthIsTheLowestCornerHeight) {
  const Vec3 half(0.2, 0.1, 0.05);
  const Mat3 R = AxisAngle(Vec3(1.0, 2.0, 3.0).normalized(), 0.7);
  const Model model = ModelWith({Box(half, Transform::Identity())});
  // Put the lowest corner 7 mm below the ground.
  std::vector<Vec3> corners = Corners(half, Pose(R, Vec3::Zero()));
  const Vec3 lowest = *std::min_element(corners.begin(), corners.end(),
                                        [](const Vec3& u, const Vec3& v) { return u.z() < v.z(); });
  const Vec3 p(0.021, -0.034, -0.007 - lowest.z());
  const ContactSet cs = Collide(model, Flat(0.05, Interpolation::kSmooth), Pose(R, p));
  ASSERT_GE(cs.count, 1);
  const Contact* deepest = &cs.contacts[0];
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    if (c.depth > deepest->depth) deepest = &c;
    EXPECT_NEAR((c.n_W - Vec3::UnitZ()).norm(), 0.0, kTol);
    EXPECT_NEAR(c.depth, -c.p_W.z(), kTol);  // on flat ground z = 0
  }
  EXPECT_NEAR(deepest->depth, 0.007, kTol);
  EXPECT_NEAR((deepest->p_W - (lowest + p)).norm(), 0.0, kTol);
}

TEST(BodyCollisionTest, GapWithinTheMarginIsAContactWithNegativeDepth) {
  const double r = 0.04;
  const Model model = ModelWith({Capsule(r, 0.15, Pose(RotY(M_PI / 2), Vec3::Zero()))});
  const double margin = model.options.contact_margin;  // at rest: no speculative growth
  const Heightfield terrain = Flat(0.1, Interpolation::kSmooth);
  const double gap = 0.6 * margin;
  const ContactSet near = Collide(model, terrain, Pose(Mat3::Identity(), Vec3(0, 0, r + gap)));
  ASSERT_GE(near.count, 1);
  for (int k = 0; k < near.count; ++k) EXPECT_NEAR(near.contacts[k].depth, -gap, kTol);
  EXPECT_EQ(Collide(model, terrain, Pose(Mat3::Identity(), Vec3(0, 0, r + 1.4 * margin))).count, 0);
}

// Random mixed terrain and random poses near it: every contact has a unit normal pointing into
// the robot (the shape's centre lies on its positive side), the point lies on the shape's
// surface, and the depth is within the detection range.
TEST(BodyCollisionTest, ContactsOnRandomTerrainAreWellFormed) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 31;
  const double cs = 0.06;
  std::vector<double> heights(n * n);
  for (double& h : heights) h = 0.03 * u(rng);
  std::vector<Interpolation> modes((n - 1) * (n - 1));
  for (Interpolation& m : modes) m = u(rng) > 0.3 ? Interpolation::kBlocky : Interpolation::kSmooth;
  const Heightfield terrain(n, n, cs, Eigen::Vector2d(-0.9, -0.9), heights, modes);
  const double r = 0.035, hl = 0.12;
  const Vec3 half(0.15, 0.08, 0.05);
  const Model model =
      ModelWith({Capsule(r, hl, Transform::Identity()), Box(half, Transform::Identity())});
  int total = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Mat3 R = AxisAngle(Vec3(u(rng), u(rng), u(rng)).normalized(), M_PI * u(rng));
    const Vec3 p(0.5 * u(rng), 0.5 * u(rng), 0.0);
    Transform X_WB = Pose(R, p);
    // The lowest shape point between 2 cm below and 1 cm above the terrain under the centre.
    const double lowest = -std::max(R.row(2).cwiseAbs().dot(half), hl * std::abs(R(2, 2)) + r);
    X_WB.p.z() = terrain.Height(p.x(), p.y()) - lowest - 0.005 + 0.015 * u(rng);
    const ContactSet set = Collide(model, terrain, X_WB);
    total += set.count;
    for (int k = 0; k < set.count; ++k) {
      const Contact& c = set.contacts[k];
      const Vec3 centre = X_WB.p;  // both shapes are centred on the base origin
      EXPECT_NEAR(c.n_W.norm(), 1.0, 1e-9);
      EXPECT_GE(c.n_W.z(), -1e-12);
      EXPECT_GT((centre - c.p_W).dot(c.n_W), 0.0);
      EXPECT_GT(c.depth, -model.options.contact_margin - 1e-9);
      EXPECT_LT(c.depth, 0.1) << "shape " << c.shape << " n " << c.n_W.transpose();
      const Vec3 p_S = R.transpose() * (c.p_W - X_WB.p);
      if (c.shape == 0) {
        const double z = std::clamp(p_S.z(), -hl, hl);
        EXPECT_NEAR((p_S - Vec3(0, 0, z)).norm(), r, kTol);
      } else {
        EXPECT_LE((p_S.cwiseAbs() - half).maxCoeff(), kTol);
        EXPECT_NEAR((p_S.cwiseAbs() - half).maxCoeff(), 0.0, kTol);
      }
    }
  }
  EXPECT_GT(total, 200);
}

// A V-shaped valley z = s |x| of smooth cells: two planes meeting at a crease on the grid line
// x = 0.
Heightfield Valley(double s) {
  return Grid(
      41, 0.1, [s](double x, double) { return s * std::abs(x); }, Interpolation::kSmooth);
}

// A random rough field of smooth cells (heights within +-amplitude), seeded.
Heightfield RoughField(double cs, double amplitude, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-amplitude, amplitude);
  return Grid(
      static_cast<int>(std::lround(2.0 / cs)) + 1, cs, [&](double, double) { return u(rng); },
      Interpolation::kSmooth);
}

TEST(BodyCollisionTest, CapsuleAcrossAValleyTouchesBothSlopesAtTheExactDepth) {
  const double s = 0.6, r = 0.04, hl = 0.15, sink = 0.01;
  const double root = std::sqrt(1.0 + s * s);
  // Axis along x, centred over the crease; each end sphere `sink` deep into its slope.
  const Model model = ModelWith({Capsule(r, hl, Pose(RotY(M_PI / 2), Vec3::Zero()))});
  const double z = s * hl + (r - sink) * root;
  const ContactSet cs = Collide(model, Valley(s), Pose(Mat3::Identity(), Vec3(0.0, 0.021, z)));
  ASSERT_EQ(cs.count, 2);
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    const double side = c.p_W.x() > 0.0 ? 1.0 : -1.0;
    const Vec3 n = Vec3(-side * s, 0.0, 1.0) / root;
    EXPECT_NEAR((c.n_W - n).norm(), 0.0, kTol);
    EXPECT_NEAR(c.depth, sink, kTol);
    EXPECT_NEAR((c.p_W - (Vec3(side * hl, 0.021, z) - r * n)).norm(), 0.0, kTol);
  }
  EXPECT_LT(cs.contacts[0].p_W.x() * cs.contacts[1].p_W.x(), 0.0);  // one on each slope
}

// The gap of the capsule (segment a-b, radius r) to a continuous terrain by brute force,
// independent of NearestTerrainPoint: the surface sampled through terrain.Height on a grid of
// spacing about `step`, aligned with the cells, around the capsule (reaching `reach` beyond it),
// and the least distance of a sample to the segment (in closed form: the limit of dense sampling
// along it), minus r. Valid while the segment stays above the surface, which *axis_clearance
// reports (the least height above the terrain of 1001 points along the segment, m).
double BruteForceGap(const Heightfield& terrain, const Vec3& a, const Vec3& b, double r,
                     double reach, double step, double* axis_clearance) {
  *axis_clearance = 1e30;
  for (int k = 0; k <= 1000; ++k) {
    const Vec3 p = a + (k / 1000.0) * (b - a);
    *axis_clearance = std::min(*axis_clearance, p.z() - terrain.Height(p.x(), p.y()));
  }
  const Vec3 lo = a.cwiseMin(b).array() - (r + reach);
  const Vec3 hi = a.cwiseMax(b).array() + (r + reach);
  const Vec3 ab = b - a;
  // Samples on the cell grid refined `step` times finer: the cells' edges and vertices (where the
  // surface has creases and peaks) are sampled exactly.
  const double h = terrain.cell_size() / std::round(terrain.cell_size() / step);
  const Eigen::Vector2d o = terrain.origin();
  double best2 = 1e30;
  for (long j = std::lround(std::floor((lo.y() - o.y()) / h));
       j <= std::lround(std::ceil((hi.y() - o.y()) / h)); ++j) {
    for (long i = std::lround(std::floor((lo.x() - o.x()) / h));
         i <= std::lround(std::ceil((hi.x() - o.x()) / h)); ++i) {
      const double x = o.x() + i * h, y = o.y() + j * h;
      const Vec3 q(x, y, terrain.Height(x, y));
      const double t = std::clamp((q - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      best2 = std::min(best2, (q - a - t * ab).squaredNorm());
    }
  }
  return std::sqrt(best2) - r;
}

// Capsules at random poses near a V-shaped valley (lying across its crease) and a random rough
// field: the deepest contact matches the brute-force depth to 1e-4 m, no contact is deeper than
// it, every contact point is on the capsule's surface (and a sphere contact's terrain point on the
// terrain's), and every capsule that brute force finds penetrating (or within the margin by more
// than 1 mm) gets a contact. The regression test for capsules sinking unreported through rough
// ground across the triangle edges of the former FCL path.
class CapsuleBruteForceTest : public ::testing::TestWithParam<int> {};

TEST_P(CapsuleBruteForceTest, DeepestDepthMatchesAndNoPenetrationIsMissed) {
  const bool valley = GetParam() == 0;
  const Heightfield terrain = valley ? Valley(0.5) : RoughField(0.1, 0.04, 11);
  std::mt19937 rng(valley ? 5 : 6);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double margin = robots::AnymalC().options.contact_margin;
  int penetrating = 0, within_margin = 0, sphere_contacts = 0;
  double worst_error = 0.0;
  for (int trial = 0; trial < 300; ++trial) {
    const double r = 0.0275 + 0.0125 * u(rng), hl = 0.08 + 0.04 * u(rng);
    // Axis at up to 0.5 rad from horizontal; across the valley's crease (x), any yaw on the field.
    const double yaw = valley ? 0.7 * u(rng) : M_PI * u(rng), pitch = 0.5 * u(rng);
    const Vec3 dir(std::cos(yaw) * std::cos(pitch), std::sin(yaw) * std::cos(pitch),
                   std::sin(pitch));
    const Vec3 centre_xy(valley ? 0.08 * u(rng) : 0.6 * u(rng), 0.6 * u(rng), 0.0);
    // The bottom of the lower end between 2.5 cm below and 1.5 cm above the terrain under it.
    const Vec3 low_end = centre_xy - (dir.z() > 0.0 ? hl : -hl) * Vec3(dir.x(), dir.y(), 0.0);
    Vec3 centre = centre_xy;
    centre.z() = terrain.Height(low_end.x(), low_end.y()) + hl * std::abs(dir.z()) + r - 0.005 +
                 0.02 * u(rng);
    const Mat3 R = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), dir).toRotationMatrix();
    const Vec3 a = centre - hl * dir, b = centre + hl * dir;
    double clearance = 0.0;
    const double gap = BruteForceGap(terrain, a, b, r, margin, 5e-4, &clearance);
    if (clearance < 0.01) continue;  // the axis (nearly) inside the terrain: not a fair case

    const Model model = ModelWith({Capsule(r, hl, Transform::Identity())});
    const ContactSet cs = Collide(model, terrain, Pose(R, centre));
    double deepest = -1e30;
    for (int k = 0; k < cs.count; ++k) {
      const Contact& c = cs.contacts[k];
      deepest = std::max(deepest, c.depth);
      EXPECT_NEAR(c.n_W.norm(), 1.0, 1e-12);
      EXPECT_LE(c.depth, -gap + 1e-4) << "trial " << trial;
      // On the capsule's surface.
      const double t = std::clamp((c.p_W - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
      EXPECT_NEAR((c.p_W - a - t * (b - a)).norm(), r, kTol) << "trial " << trial;
      // A sphere contact (p_W + r n_W on the axis: a minimum) has p_W + depth n_W on the terrain
      // surface; an end's rim contact is at its depth below the tangent plane there.
      const Vec3 centre_point = c.p_W + r * c.n_W;
      const double tc = std::clamp((centre_point - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
      if ((centre_point - a - tc * (b - a)).norm() < 1e-9) {
        ++sphere_contacts;
        const Vec3 q = c.p_W + c.depth * c.n_W;
        EXPECT_NEAR(q.z(), terrain.Height(q.x(), q.y()), kTol) << "trial " << trial;
      }
    }
    if (gap < 0.0) {
      ++penetrating;
      EXPECT_GE(cs.count, 1) << "missed penetration " << -gap << " m, trial " << trial;
    }
    if (gap < margin - 1e-3) {
      ++within_margin;
      ASSERT_GE(cs.count, 1) << "missed gap " << gap << " m, trial " << trial;
      EXPECT_NEAR(deepest, -gap, 1e-4) << "trial " << trial;
      worst_error = std::max(worst_error, std::abs(deepest + gap));
    }
  }
  EXPECT_GE(penetrating, 50);
  EXPECT_GE(within_margin, 100);
  EXPECT_GE(sphere_contacts, 100);
  std::printf(
      "%s: %d penetrating, %d within the margin, %d sphere contacts, worst depth error %.2g m\n",
      valley ? "valley" : "rough field", penetrating, within_margin, sphere_contacts, worst_error);
}

INSTANTIATE_TEST_SUITE_P(ValleyAndRoughField, CapsuleBruteForceTest, ::testing::Values(0, 1));

// The capsule refinement starts from where the last step's contacts on the capsule lie
// (data.solver.previous): that changes the path (the last bits of the answers differ), not the
// contacts. Capsules near the random rough field, each collided at a pose and again 2 mm and
// 0.01 rad away, with the first pose's contacts as the last step's, with garbage ones (random
// points and normals, a NaN), and with none: the same contacts to the refinement's tolerance,
// wherever the capsule's axis is clear of the terrain.
TEST(BodyCollisionTest, CapsuleRefinementHintsChangeThePathNotTheContacts) {
  const Heightfield terrain = RoughField(0.1, 0.04, 11);
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int compared = 0, differing_bits = 0;
  for (int trial = 0; trial < 600; ++trial) {
    const double r = 0.0275 + 0.0125 * u(rng), hl = 0.08 + 0.04 * u(rng);
    const double yaw = M_PI * u(rng), pitch = 0.5 * u(rng);
    const Vec3 dir(std::cos(yaw) * std::cos(pitch), std::sin(yaw) * std::cos(pitch),
                   std::sin(pitch));
    Vec3 centre(0.6 * u(rng), 0.6 * u(rng), 0.0);
    centre.z() = terrain.Height(centre.x(), centre.y()) + r + 0.01 * u(rng);
    const Mat3 R = Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), dir).toRotationMatrix();
    // The axis clear of the terrain by 1 cm, plus the 3 mm the next pose moves (as in
    // CapsuleBruteForceTest: inside the terrain, g has kinks and which of them a refinement
    // settles on depends on where it starts).
    bool clear = true;
    for (int k = 0; k <= 100; ++k) {
      const Vec3 p = centre + (k / 50.0 - 1.0) * hl * dir;
      clear = clear && p.z() - terrain.Height(p.x(), p.y()) > 0.01 + 0.003;
    }
    if (!clear) continue;
    const Model model = ModelWith({Capsule(r, hl, Transform::Identity())});
    Data data(model);
    data.X_WB[0] = Pose(R, centre);
    ContactSet first;
    CollideBodies(model, terrain, data, &first);
    if (first.count == 0) continue;
    // The next pose, and its contacts without hints.
    data.X_WB[0] = Pose(AxisAngle(Vec3(u(rng), u(rng), u(rng)).normalized(), 0.01) * R,
                        centre + 0.002 * Vec3(u(rng), u(rng), u(rng)).normalized());
    ContactSet plain;
    CollideBodies(model, terrain, data, &plain);
    const auto with_previous = [&](const std::vector<Contact>& previous) {
      data.solver.num_previous = static_cast<int>(previous.size());
      std::copy(previous.begin(), previous.end(), data.solver.previous.begin());
      ContactSet hinted;
      CollideBodies(model, terrain, data, &hinted);
      data.solver.num_previous = 0;
      return hinted;
    };
    std::vector<Contact> garbage(3);
    for (Contact& c : garbage) {
      c.shape = 0;
      c.p_W = centre + 0.3 * Vec3(u(rng), u(rng), u(rng));
      c.n_W = Vec3(u(rng), u(rng), u(rng)).normalized();
    }
    garbage[2].p_W.x() = std::numeric_limits<double>::quiet_NaN();
    for (const ContactSet& hinted :
         {with_previous(
              std::vector<Contact>(first.contacts.begin(), first.contacts.begin() + first.count)),
          with_previous(garbage)}) {
      ASSERT_EQ(hinted.count, plain.count) << "trial " << trial;
      ++compared;
      bool same_bits = true;
      for (int k = 0; k < plain.count; ++k) {
        const Contact &a = plain.contacts[k], &b = hinted.contacts[k];
        // The refinement bounds the gap at its minimum (to 1e-7 m), not where along a nearly
        // level minimum it stops: there the normal turns with the surface's curvature over the
        // spread (up to 2.5e-4 rad seen here), the point moves along the axis by tens of um.
        EXPECT_NEAR(a.depth, b.depth, 1e-6) << "trial " << trial;
        EXPECT_LT((a.n_W - b.n_W).norm(), 1e-3) << "trial " << trial;
        EXPECT_LT((a.p_W - b.p_W).norm(), 1e-4) << "trial " << trial;
        same_bits = same_bits && a.depth == b.depth && a.p_W == b.p_W;
      }
      if (!same_bits) ++differing_bits;
    }
  }
  std::printf("%d hinted collisions compared, %d not the same bits\n", compared, differing_bits);
  EXPECT_GE(compared, 300);
  EXPECT_GE(differing_bits, compared / 5);  // the hints are read
}

TEST(BodyCollisionTest, YawedCapsuleEndPushedIntoBlockyRiserGetsHorizontalNormal) {
  const double r = 0.04, hl = 0.12, push = 0.01, yaw = 0.3;
  // Horizontal axis at `yaw` from the riser's line (y), its +x end `push` into the riser.
  const Model model = ModelWith({Capsule(r, hl, Pose(RotX(M_PI / 2), Vec3::Zero()))});
  const Mat3 R = AxisAngle(Vec3::UnitZ(), -yaw);
  const double end_x = hl * std::sin(yaw);  // of the +x end, from the centre
  const ContactSet cs = Collide(model, Step(), Pose(R, Vec3(push - r - end_x, 0.033, 0.1)));
  ASSERT_GE(cs.count, 1);
  const Contact* deepest = &cs.contacts[0];
  for (int k = 0; k < cs.count; ++k) {
    const Contact& c = cs.contacts[k];
    if (c.depth > deepest->depth) deepest = &c;
    EXPECT_NEAR((c.n_W - Vec3(-1.0, 0.0, 0.0)).norm(), 0.0, kTol);
  }
  EXPECT_NEAR(deepest->depth, push, kTol);
  EXPECT_NEAR(deepest->p_W.x(), push, kTol);
}

// The ANYmal C's own shapes (base box, thigh and shank capsules) at random poses touching
// generated rough terrain and stepping stones make no heap allocation.
TEST(BodyCollisionTest, RobotShapesOnRoughTerrainDoNotAllocate) {
  const Model model = robots::AnymalC();
  terrains::GeneratorParams params;
  params.difficulty = 1.0;
  params.platform_size = 0.0;
  const Heightfield rough = terrains::Generate(terrains::TerrainType::kRough, params);
  const Heightfield stones = terrains::Generate(terrains::TerrainType::kSteppingStones, params);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Data data(model);
  ContactSet contacts;
  int box_contacts = 0;
  testing::AllocationScope scope;
  for (int k = 0; k < 100; ++k) {
    for (const Heightfield* terrain : {&rough, &stones}) {
      data.q = NeutralConfiguration();
      data.q.tail<kNumJoints>() = model.q_stand + 0.3 * VecJ::NullaryExpr([&] { return u(rng); });
      const double x = 4.0 + 2.0 * u(rng), y = 4.0 + 2.0 * u(rng);
      data.q[0] = x;
      data.q[1] = y;
      data.q[2] = terrain->Height(x, y) + 0.1 + 0.05 * u(rng);  // base box near the ground
      const Eigen::Quaterniond quat(AxisAngle(Vec3(u(rng), u(rng), 2.0).normalized(), u(rng)));
      data.q.segment<4>(3) << quat.w(), quat.x(), quat.y(), quat.z();
      ForwardKinematics(model, &data);
      contacts.Clear();
      CollideBodies(model, *terrain, data, &contacts);
      for (int c = 0; c < contacts.count; ++c) box_contacts += contacts.contacts[c].shape == 0;
    }
  }
  EXPECT_EQ(scope.Count(), 0);
  EXPECT_GT(box_contacts, 100);
}

TEST(BodyCollisionTest, TouchingCapsulesDoNotAllocate) {
  const Model model = ModelWith(
      {Capsule(0.04, 0.1, Pose(RotY(M_PI / 2), Vec3(0.0, 0.1, 0.0))),
       Capsule(0.0175, 0.12,
               Pose(AxisAngle(Vec3(1.0, 1.0, 0.0).normalized(), 1.2), Vec3(0.05, -0.1, 0.0)))});
  const Heightfield rough = RoughField(0.1, 0.04, 3);
  const Heightfield step = Step();
  Data data(model);
  ContactSet contacts;
  int touching = 0;
  testing::AllocationScope scope;
  for (int k = 0; k < 50; ++k) {
    data.X_WB[0] = Pose(AxisAngle(Vec3::UnitZ(), 0.1 * k), Vec3(0.02 * k - 0.5, 0.01 * k, 0.02));
    for (const Heightfield* terrain : {&rough, &step}) {
      contacts.Clear();
      CollideBodies(model, *terrain, data, &contacts);
      touching += contacts.count > 0;
    }
  }
  EXPECT_EQ(scope.Count(), 0);
  EXPECT_GT(touching, 50);
}

}  // namespace
}  // namespace springbok::engine
