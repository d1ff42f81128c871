// The full physics step with contacts: standing, friction, drops, walls, stress and determinism
// (the checks of the contacts issue).
#include <gtest/gtest.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include "engine/arrow_factor.h"
#include "engine/body_collision.h"
#include "engine/contact_solver.h"
#include "engine/crba.h"
#include "engine/foot_collision.h"
#include "engine/kinematics.h"
#include "engine/rnea.h"
#include "engine/step.h"
#include "robots/anymal_c.h"
#include "robots/standing.h"
#include "terrains/generators.h"
#include "tests/support/alloc_counter.h"
#include "tests/support/mechanics.h"

namespace springbok::engine {
namespace {

terrains::Heightfield Flat(double size = 8.0) {
  terrains::GeneratorParams params;
  params.size_x = params.size_y = size;
  return terrains::Generate(terrains::TerrainType::kFlat, params);
}

// The centre of a terrain's grid (generated tiles span [0, size]^2).
Eigen::Vector2d Centre(const terrains::Heightfield& terrain) {
  return 0.5 * (terrain.origin() + terrain.far_corner());
}

// A robot standing at (dx, dy) from the terrain's centre (robots::PlaceStanding()).
Data StandingRobot(const Model& model, const terrains::Heightfield& terrain, double dx = 0.0,
                   double dy = 0.0) {
  Data d(model);
  robots::PlaceStanding(model, terrain, Centre(terrain).x() + dx, Centre(terrain).y() + dy, &d);
  return d;
}

// A tile of `type` at difficulty 1, the hardest.
terrains::Heightfield Hardest(terrains::TerrainType type, std::uint64_t seed) {
  terrains::GeneratorParams params;
  params.difficulty = 1.0;
  params.seed = seed;
  return terrains::Generate(type, params);
}

// New PD targets drawn uniformly within +-0.5 rad of the standing pose (as the benchmark's).
void RandomTargets(const Model& model, std::mt19937_64* rng, Data* d) {
  for (int j = 0; j < kNumJoints; ++j) {
    d->q_target[j] = model.q_stand[j] + std::uniform_real_distribution<double>(-0.5, 0.5)(*rng);
  }
}

double MaxPenetration(const Data& d) {
  double depth = 0.0;
  for (int i = 0; i < d.contacts.count; ++i) depth = std::max(depth, d.contacts.contacts[i].depth);
  return depth;
}

// Kinetic + gravitational + PD-spring energy (the PD spring is a conservative part of the
// actuator; its damping and the contacts may only take energy out).
double MechanicalEnergy(const Model& model, Data* d) {
  double e = testing::KineticEnergy(model, d);
  for (int b = 0; b < kNumBodies; ++b) {
    const Vec3 c = d->X_WB[b].ActPoint(model.inertia[b].Com());
    e -= model.inertia[b].mass * model.options.gravity.dot(c);
  }
  const VecJ err = d->q.tail<kNumJoints>() - d->q_target;
  e += 0.5 * err.dot(model.actuator.kp.cwiseProduct(err));
  return e;
}

// Check 1: standing on flat ground under PD, after 2 s. With Kp 80 and Kd 2 the sag into the
// stance is a lightly damped mode (damping ratio about 0.1, decay rate about 0.8 /s), so the robot
// is first settled into its stance with Kd 20 (1 s) and then held with the default gains for 2 s:
// what is checked is that the hard contacts rest without creep or jitter.
TEST(ContactTest, StandsOnFlatGround) {
  Model settle_model = robots::AnymalC();
  settle_model.actuator.kd.setConstant(20.0);
  const Model model = robots::AnymalC();
  const terrains::Heightfield ground = Flat();
  Data d = StandingRobot(model, ground);
  for (int i = 0; i < 200; ++i) Step(settle_model, ground, &d);
  for (int i = 0; i < 400; ++i) Step(model, ground, &d);
  const double speed = d.v.head<3>().norm();
  double fz = 0.0;
  for (const Vec3& f : d.foot_force_W) fz += f.z();
  const double weight = -model.TotalMass() * model.options.gravity.z();
  std::printf("standing after 2 s: base speed %.3g m/s, penetration %.3g m, sum Fz / mg = %.5f\n",
              speed, MaxPenetration(d), fz / weight);
  EXPECT_LT(speed, 1e-3);
  EXPECT_LT(MaxPenetration(d), 1e-3);
  EXPECT_NEAR(fz / weight, 1.0, 0.01);
  for (int l = 0; l < kNumLegs; ++l) EXPECT_TRUE(d.foot_contact[l]) << "leg " << l;
}

// Check 2: on a 30 degree incline (gravity rotated about y), friction 0.8 holds the standing
// robot, friction 0.3 lets it slide at g (sin 30 - 0.3 cos 30). Under the default gains the
// legs give way and the robot tips over downhill (friction is not the limit: it does so at
// friction 50 too), so the legs are stiffened to Kp 800, Kd 40 to make it a friction test.
TEST(ContactTest, FrictionOnIncline) {
  const double slope = std::numbers::pi / 6.0;
  Model model = robots::AnymalC();
  model.actuator.kp.setConstant(800.0);
  model.actuator.kd.setConstant(40.0);
  model.options.gravity = 9.81 * Vec3(std::sin(slope), 0.0, -std::cos(slope));
  const terrains::Heightfield ground = Flat(40.0);
  // Settle with high friction first (the robot sinks into its stance), then measure.
  auto settled = [&](double mu) {
    Data d = StandingRobot(model, ground);
    d.foot_friction.fill(5.0);
    for (int i = 0; i < 200; ++i) Step(model, ground, &d);
    d.foot_friction.fill(mu);
    return d;
  };

  Data hold = settled(0.8);
  const Vec3 start = hold.q.head<3>();
  for (int i = 0; i < 400; ++i) Step(model, ground, &hold);
  const double moved = (hold.q.head<3>() - start).norm();
  std::printf("incline mu 0.8: base moved %.3g m in 2 s\n", moved);
  EXPECT_LT(moved, 2e-3);

  Data slide = settled(0.3);
  for (int i = 0; i < 40; ++i) Step(model, ground, &slide);  // let the slip establish
  const double v0 = slide.v[0], t0 = slide.time;             // base x velocity (base stays level)
  for (int i = 0; i < 100; ++i) Step(model, ground, &slide);
  const Vec3 v1_W = BaseRotation(slide.q) * Vec3(slide.v.head<3>());
  const Vec3 v0_W(v0, 0.0, 0.0);
  const double accel = (v1_W.x() - v0_W.x()) / (slide.time - t0);
  const double expected = 9.81 * (std::sin(slope) - 0.3 * std::cos(slope));
  std::printf("incline mu 0.3: acceleration %.4f m/s^2, expected %.4f\n", accel, expected);
  EXPECT_NEAR(accel, expected, 0.05 * expected);
}

// Check 3: a drop from 0.5 m onto flat ground and onto stairs: mechanical energy never rises
// across the impact, penetration stays below 5 mm, no NaN.
void DropTest(const terrains::Heightfield& terrain, const char* name) {
  const Model model = robots::AnymalC();
  Data d = StandingRobot(model, terrain);
  d.q[2] += 0.5;
  double energy = MechanicalEnergy(model, &d);
  double worst_rise = 0.0, worst_depth = 0.0;
  for (int i = 0; i < 300; ++i) {
    Step(model, terrain, &d);
    ASSERT_TRUE(d.q.allFinite() && d.v.allFinite()) << name << " step " << i;
    const double e = MechanicalEnergy(model, &d);
    worst_rise = std::max(worst_rise, e - energy);
    worst_depth = std::max(worst_depth, MaxPenetration(d));
    energy = e;
  }
  std::printf("drop on %s: largest energy rise in a step %.3g J, deepest penetration %.3g m\n",
              name, worst_rise, worst_depth);
  EXPECT_LE(worst_rise, 1e-6 * std::abs(energy) + 1e-3);
  EXPECT_LT(worst_depth, 5e-3);
}

TEST(ContactTest, DropOnFlatGround) { DropTest(Flat(), "flat"); }

TEST(ContactTest, DropOnStairs) {
  terrains::GeneratorParams params;
  params.difficulty = 0.5;
  params.platform_size = 0.0;
  DropTest(terrains::Generate(terrains::TerrainType::kStairsUp, params), "stairs");
}

// Check 4: a shank driven horizontally at 1 m/s into a 15 cm step wall does not pass through it.
TEST(ContactTest, ShankStopsAtStepWall) {
  Model model = robots::AnymalC();
  model.options.gravity.setZero();
  // A blocky step 15 cm high whose riser is at x = 1 m.
  const int n = 81;
  const double cell = 0.05;
  std::vector<double> heights(n * n, 0.0);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) heights[j * n + i] = (-2.0 + cell * i >= 1.0) ? 0.15 : 0.0;
  }
  const terrains::Heightfield step(n, n, cell, Eigen::Vector2d(-2.0, -2.0), heights,
                                   terrains::Interpolation::kBlocky);
  // Legs straight down with the feet hovering 2 cm above the floor: the shanks face the riser.
  Data d(model);
  d.q.tail<kNumJoints>().setZero();
  d.q_target = d.q.tail<kNumJoints>();
  ForwardKinematics(model, &d);
  d.q[2] = 0.02 + model.foot_radius - d.p_WF[0].z();
  d.q[0] = 1.0 - 0.35 - d.p_WF[0].x();  // front feet 35 cm before the wall
  d.v[0] = 1.0;
  double max_x = -1e9;
  for (int i = 0; i < 200; ++i) {
    Step(model, step, &d);
    ForwardKinematics(model, &d);
    for (int l = 0; l < 2; ++l) {
      // The front shank's lowest 10 cm and the foot: their front surface stays behind the wall.
      const Vec3 p = d.p_WF[l];
      max_x = std::max(max_x, p.x() + model.foot_radius);
    }
  }
  std::printf("shank into wall: front-most foot surface x = %.4f m (wall at 1.0)\n", max_x);
  EXPECT_LT(max_x, 1.0 + 5e-3);
  EXPECT_LT(d.v[0], 0.5);  // stopped (or bounced back), not passed
}

// A state traced in StressOnEveryTerrainSpawnedAllOverTheTile (stepping stones, seed 3; the
// trajectory of a build whose joint sines differed from glibc's in the last bit): the right hind
// shank at 7.8 m/s pivots over the top edge of a stone into its wall (margin 6.3 cm). With
// contacts at the capsule's minima alone it sank 1.3, 1.8, 2.2, 2.7 cm into the wall in the next
// four steps; a fast capsule's samples within the margin are contacts too (CollideCapsule), and
// it stays within 0.4 cm.
TEST(ContactTest, FastShankOverAStoneEdgeIsHeldBySampleContacts) {
  const Model model = robots::AnymalC();
  const terrains::Heightfield terrain = Hardest(terrains::TerrainType::kSteppingStones, 3);
  Data d(model);
  d.q << 3.493987466303103, 4.9216436178007283, 0.25914083784679826, 0.97857017711136385,
      -0.15969404428258227, -0.12984412618949925, 0.0062228275721219525, -0.17439290292422471,
      0.1230899971245807, -1.0731790425037788, 0.17996184899567563, 0.19172416913244039,
      -0.91988533960747088, 0.011550232947898259, -0.45262508036711135, 0.83542145629530118,
      -0.19662007364186937, -0.10384378377367463, 1.3581192469707652;
  d.v << 0.0036729028923072789, 0.030984782725629434, 0.03639206321312978, 2.2127682912443265,
      -0.66803083647175732, 0.43928090432061256, -2.9595384245392422, 5.0115850632737704,
      -7.8967518756173591, -2.8635968713632831, 0.74001777657735002, 0.37153856742396307,
      -1.7781835104269466, 1.5846381407678243, -1.812744099177225, -1.7483836381623004,
      1.9288377324175561, 0.63320482051376459;
  VecJ first, then;
  first << -0.69611715241319438, 0.20613753721879335, -1.478376495032764, -0.076214450247884397,
      0.56770722019058606, 0.1658163796984391, 0.20220293144689819, -1.3799940638482493,
      0.80087818217639195, 0.2779836486409647, 0.30015199346038179, -0.16914617598329393;
  then << 0.10924901306472942, 0.0087066532988513412, -1.4190974829805081, 0.055003134115995223,
      0.38032213493018696, -0.46550738774902145, -0.6871017543418928, -0.15455080963124579,
      0.35311258661798428, 0.56367747259468659, 0.29220754947531224, 0.47731722708670388;
  const int shank = LegBody(3, 2);
  double deepest = 0.0;
  for (int i = 0; i < 10; ++i) {
    d.q_target = i < 4 ? first : then;
    Step(model, terrain, &d);
    for (int k = 0; k < d.contacts.count; ++k) {
      const Contact& c = d.contacts.contacts[k];
      if (c.body == shank) deepest = std::max(deepest, c.depth);
    }
  }
  std::printf("fast shank over a stone edge: deepest shank contact %.4f m\n", deepest);
  EXPECT_LT(deepest, 0.01);
}

// Where a stress run puts a robot back: the terrain's centre, or a random clear spot over the
// tile (see StressOnEveryTerrain).
enum class Spawn { kCentre, kSpread };

// The deepest overlap of a placed robot with the terrain (m): feet and body shapes at rest.
double PlacedOverlap(const Model& model, const terrains::Heightfield& terrain, Data* d) {
  ForwardKinematics(model, d);
  ContactSet contacts;
  contacts.Clear();
  CollideFeet(model, terrain, *d, &contacts);
  CollideBodies(model, terrain, *d, &contacts);
  double depth = 0.0;
  for (int k = 0; k < contacts.count; ++k) depth = std::max(depth, contacts.contacts[k].depth);
  return depth;
}

void StressOnTerrain(const Model& model, terrains::TerrainType type, Spawn spawn) {
  const terrains::Heightfield terrain = Hardest(type, 3);
  std::mt19937_64 rng(7);
  // Spread: x, y uniform in +-2.5 m from the centre, redrawn until the standing robot placed
  // there overlaps the terrain by at most 1 mm (not inside a wall or over a stone's edge).
  const auto place = [&] {
    if (spawn == Spawn::kCentre) return StandingRobot(model, terrain);
    std::uniform_real_distribution<double> u(-2.5, 2.5);
    for (;;) {
      Data d = StandingRobot(model, terrain, u(rng), u(rng));
      if (PlacedOverlap(model, terrain, &d) <= 1e-3) return d;
    }
  };
  const double wander = spawn == Spawn::kCentre ? 3.0 : 3.6;
  Data d = place();
  double worst_depth = 0.0, worst_energy = 0.0;
  int resets = 0, worst_step = -1, worst_body = -1, worst_leg = -1;
  for (int i = 0; i < 100000; ++i) {
    if (i % 4 == 0) {
      for (int j = 0; j < kNumJoints; ++j) {
        const double lo = std::max(model.q_lower[j], model.q_stand[j] - 1.0);
        const double hi = std::min(model.q_upper[j], model.q_stand[j] + 1.0);
        d.q_target[j] = std::uniform_real_distribution<double>(lo, hi)(rng);
      }
    }
    Step(model, terrain, &d);
    ASSERT_TRUE(d.q.allFinite() && d.v.allFinite())
        << terrains::TerrainTypeName(type) << " step " << i;
    for (int k = 0; k < d.contacts.count; ++k) {
      const Contact& c = d.contacts.contacts[k];
      if (c.depth <= worst_depth) continue;
      worst_depth = c.depth;
      worst_step = i;
      worst_body = c.body;
      worst_leg = c.leg;
    }
    worst_energy = std::max(worst_energy, testing::KineticEnergy(model, &d));
    const bool fallen = d.q[2] - terrain.Height(d.q[0], d.q[1]) < 0.15 ||
                        BaseRotation(d.q)(2, 2) < 0.0 ||
                        (d.q.head<2>() - Centre(terrain)).norm() > wander;
    if (fallen || i % 2000 == 1999) {
      const VecJ targets = d.q_target;
      d = place();
      d.q_target = targets;
      ++resets;
    }
  }
  // Where the deepest one was: a foot (leg >= 0) or a body shape (leg -1) of body `body`.
  std::printf(
      "stress %-6s %-16s: deepest penetration %.4f m (step %d, body %d, leg %d), largest kinetic "
      "energy %.1f J, %d resets\n",
      spawn == Spawn::kCentre ? "centre" : "spread",
      std::string(terrains::TerrainTypeName(type)).c_str(), worst_depth, worst_step, worst_body,
      worst_leg, worst_energy, resets);
  EXPECT_LT(worst_depth, 0.02) << terrains::TerrainTypeName(type);
  EXPECT_LT(worst_energy, 2000.0) << terrains::TerrainTypeName(type);
}

// Check 5: 100k steps on each terrain type at difficulty 1 with random PD targets within the
// joint limits, resampled every 20 ms: no NaN or Inf, penetration below 2 cm, kinetic energy
// bounded. A robot that falls over (or wanders 3 m away) is put back standing at the centre.
// Last measured (Release): deepest penetration 0.08-0.81 cm, kinetic energy at most 156 J. Until
// Step detected contacts again for shapes that the step's own impulses speed up beyond their
// detection margin (ContactsOutrunWithinTheStepAreDetectedAgain) it was 1.41-1.93 cm, on six of
// the nine terrains the same event, a foot at step 28229 on the flat spawn platform before the
// trajectories part: the robot spends most of its time near the centre, so this workload
// exercises the terrain's features less than its name says; the next test spreads it over the
// tile.
TEST(ContactTest, StressOnEveryTerrain) {
  const Model model = robots::AnymalC();
  for (terrains::TerrainType type : terrains::kAllTerrainTypes) {
    StressOnTerrain(model, type, Spawn::kCentre);
  }
}

// Check 5 again with the robot put back at random clear spots over the tile (+-2.5 m from the
// centre, at most 1 mm of overlap when placed, 3.6 m wander limit), so that it falls on the
// stairs, stones and obstacles themselves. Last measured (Release): deepest penetration
// 0.09-0.98 cm, kinetic energy at most 343 J (1.33-1.89 cm before the second detection, and
// 2.3 cm on stairs_down with an unrelated solver change: a foot flung 8 cm within one step by the
// base box's impact on a tread, into a riser). The holes it found: 2.2 cm for a shank lying along
// a stone's wall past its corner, resting on one end only
// (BodyCollisionTest.CapsuleAlongAStoneWallPastItsCornerIsSupportedAtTheCorner), 1.7 cm for the
// base box resting on stone edges and held at one end of the line
// (BodyCollisionTest.BoxFaceTouchingStoneEdgesIsHeldAtBothEndsOfTheLine) and 1.4-1.6 cm for
// shanks over one block edge beside another, the deeper edge's minimum missed
// (BodyCollisionTest.CapsuleOverABlockEdgeBesideAnotherEdgeGetsBothMinima), all three exposed by
// rounding changes in the solver that moved the trajectories; 3.5 cm with the base box yawed
// against an obstacle's wall (no contact for 8 steps; fixed by the edge-edge axes,
// engine/body_collision.h); 3.9-4.7 cm for a foot in a 10 cm slot beside a stone, thrown into
// one wall by the position correction's singular solve with the other wall
// (PositionCorrectionPushesAFootOutOfOneWallOfASlot); 3.2 cm for a shank over a step's inner
// corner, given only the nearer of the two edges within its radius
// (BodyCollisionTest.CapsuleOverAStepCornerGetsBothEdges); 2.1 cm for the base box across three
// stones' edges, whose far end the contact reduction left unsupported
// (BodyCollisionTest.BoxAcrossStoneEdgesIsSupportedAtBothEnds); without the leg groups
// (engine/contact.h) 2.3 cm on stairs_up, 3.3 cm on stairs_down and 15.7 cm on obstacles, feet and
// shanks left unsupported when Gauss-Seidel cycles between a foot and its shank at the 500-sweep
// cap. With one contact per foot and FCL for the base box the centre workload failed: 2.2-4.4 cm
// for feet on rough, stairs and obstacles, 7 cm for the base box between stepping stones.
TEST(ContactTest, StressOnEveryTerrainSpawnedAllOverTheTile) {
  const Model model = robots::AnymalC();
  for (terrains::TerrainType type : terrains::kAllTerrainTypes) {
    StressOnTerrain(model, type, Spawn::kSpread);
  }
}

// A state from the stress test on stairs_up (seed 3, difficulty 1, spawned over the whole tile):
// the front-left shank capsule presses on a stair edge while its foot lands on the tread below.
// Both are points of the shank, so the two contacts cannot both stick with their different gap
// targets; contact by contact, Gauss-Seidel raised the push between them sweep after sweep,
// cycled (impulse changes of 8-10 N s every sweep) and the 500-sweep cap left the foot with no
// impulse: it sank 2.6 cm in 5 steps. Solved as one leg group (engine/contact.h), both slide.
TEST(ContactTest, FootUnderACyclingShankContactStaysSupported) {
  const Model model = robots::AnymalC();
  terrains::GeneratorParams params;
  params.difficulty = 1.0;
  params.seed = 3;
  const terrains::Heightfield terrain =
      terrains::Generate(terrains::TerrainType::kStairsUp, params);
  Data d(model);
  // clang-format off
  const std::array<double, 19> q = {
      4.6669251064220116, 3.6384049265323957, 2.4409339992731605,
      0.99561821719366639, -0.00098952590451460709, 0.093505140576564796,
      -0.00041846905084933644, -0.17200310550636311, 0.2699006365297214,
      -0.83003138988020631, -0.14975550159484266, 0.40269750977886715,
      -0.91520365877730758, 0.068758769093854075, -0.040920706738531314,
      0.45775280502371563, -0.20311418389773811, -0.73116050694938062,
      1.0918670178875527,
  };
  const std::array<double, 18> v = {
      0.55374088481205141, -0.039127556716932799, -1.2173084902198152,
      -2.0353997372071304, 0.10776106535010019, 0.12623966811707671,
      4.595769519906689, -0.97571100303475644, 0.9104386591235385,
      1.0542511976932978, 1.6043176774186438, -2.4750571976707434,
      3.385272752495851, 2.9357779292195283, -9.7474180126906287,
      -1.7001613552338699, 5.6604593280429025, 3.3223419552599696,
  };
  const std::array<double, 12> targets = {
      0.28350557498528467, 0.23280185286006416, -0.69008491254854953,
      -0.016275976553715404, -0.11208605829827412, 0.099759179345477067,
      0.42853303665910675, -0.4927543146222727, -0.19930669437607867,
      0.21344174614119504, 0.19475101228084313, 1.4452516214853519,
  };
  // clang-format on
  for (int k = 0; k < 19; ++k) d.q[k] = q[k];
  for (int k = 0; k < 18; ++k) d.v[k] = v[k];
  for (int k = 0; k < 12; ++k) d.q_target[k] = targets[k];
  const Data start = d;
  int converged = 0;
  {
    const testing::AllocationScope scope;  // the leg-group solve allocates nothing either
    for (int step = 0; step < 5; ++step) {
      Step(model, terrain, &d);
      std::printf("step %d: %d sweeps, residual %.3g N s, deepest %.4f m\n", step,
                  d.solver.iterations, d.solver.residual, MaxPenetration(d));
      EXPECT_LT(MaxPenetration(d), 2e-3) << "step " << step;
      // The cycling leg is grouped once its residual's trend says plain sweeps would not
      // converge by sweep 50 (kLegGroupSweeps), not at sweep 50: 15-16 sweeps here, 53 before.
      EXPECT_LT(d.solver.iterations, 30) << "step " << step;
      if (d.solver.residual <= model.options.contact_tolerance) ++converged;
    }
    EXPECT_EQ(scope.Count(), 0);
  }
  EXPECT_GE(converged, 3);
  // Deterministic through the leg groups: the same five steps again give the same bits.
  Data again = start;
  for (int step = 0; step < 5; ++step) Step(model, terrain, &again);
  EXPECT_EQ(again.q, d.q);
  EXPECT_EQ(again.v, d.v);
}

// A foot touching several terrain features (valleys of rough ground, stair corners) is solved as
// one block (engine/contact.h). Check of that solve, independent of the solver's Delassus terms:
// after each step, the contact velocities J v_next from the point Jacobians and the new velocity
// satisfy every contact's conditions with its impulse: lambda_n >= 0, the normal velocity at
// least the target (gap / dt for a gap, 0 for an overlap) and equal to it where lambda_n > 0;
// the primary (or lone) contacts inside the Coulomb cone, not slipping when strictly inside and
// slipping against the friction on its edge; secondaries without friction. The robots walk
// randomly (PD targets resampled every 20 ms) on rough ground and stairs; the check must see
// many feet with an active secondary.
TEST(ContactTest, FootContactGroupsSatisfyTheContactConditions) {
  const Model model = robots::AnymalC();
  constexpr double kTol = 1e-4;  // m/s, and N s relative to lambda_n for the cone
  int checked_groups = 0, active_secondaries = 0, unconverged = 0, steps = 0;
  for (terrains::TerrainType type :
       {terrains::TerrainType::kRough, terrains::TerrainType::kStairsUp}) {
    const terrains::Heightfield terrain = Hardest(type, 5);
    std::mt19937_64 rng(11);
    for (int robot = 0; robot < 8; ++robot) {
      Data d = StandingRobot(model, terrain, 0.4 * (robot % 4) - 0.6, 0.8 * (robot / 4) - 0.4);
      for (int i = 0; i < 600; ++i) {
        if (i % 4 == 0) RandomTargets(model, &rng, &d);
        Step(model, terrain, &d);
        ++steps;
        const ContactSolverWorkspace& ws = d.solver;
        if (ws.residual > model.options.contact_tolerance) {
          ++unconverged;
          continue;
        }
        for (int b = 0; b < ws.num_blocks; ++b) {
          const ConstraintBlock& blk = ws.blocks[b];
          if (blk.contact < 0) continue;
          const Contact& c = d.contacts.contacts[blk.contact];
          Eigen::Matrix<double, 3, 6> Jb;
          Mat3 Jl;
          PointJacobian(model, d, c.body, c.p_W, &Jb, &Jl);
          Vec3 v_W = Jb * d.v.head<6>();
          const int leg = c.body == 0 ? -1 : LegOfJoint(c.body - 1);
          if (leg >= 0) v_W += Jl * d.v.segment<3>(6 + 3 * leg);
          const double v_n = c.n_W.dot(v_W);
          const Vec3 v_t = v_W - v_n * c.n_W;
          const Vec3 impulse_W = blk.frame.transpose() * blk.lambda;
          const double l_n = c.n_W.dot(impulse_W);
          const Vec3 l_t = impulse_W - l_n * c.n_W;
          const double target = c.depth < 0.0 ? c.depth / model.options.dt : 0.0;
          SCOPED_TRACE(::testing::Message()
                       << terrains::TerrainTypeName(type) << " robot " << robot << " step " << i
                       << " block " << b << " of " << ws.num_blocks << " (body " << c.body
                       << ", leg " << c.leg << ", primary " << blk.primary << ", secondaries "
                       << blk.num_secondaries << "), lambda " << blk.lambda.transpose()
                       << ", sweeps " << ws.iterations);
          ASSERT_GE(l_n, -1e-12);
          ASSERT_GE(v_n, target - kTol);
          if (l_n > 1e-6) {
            ASSERT_NEAR(v_n, target, kTol);
          }
          if (blk.primary >= 0) {
            ASSERT_LT(l_t.norm(), 1e-12);  // a secondary has no friction
            if (l_n > 1e-6) ++active_secondaries;
            continue;
          }
          if (blk.num_secondaries > 0) ++checked_groups;
          ASSERT_LE(l_t.norm(), blk.mu * l_n * (1.0 + 1e-9) + 1e-12);
          if (l_n <= 1e-6) continue;
          if (l_t.norm() < blk.mu * l_n * (1.0 - 1e-6)) {
            ASSERT_LT(v_t.norm(), kTol);  // sticking
          } else if (v_t.norm() > kTol) {
            ASSERT_LT(v_t.normalized().dot(l_t.normalized()), -1.0 + 1e-6);  // against the slip
          }
        }
      }
    }
  }
  std::printf("%d steps: %d foot groups checked, %d active secondaries, %d steps unconverged\n",
              steps, checked_groups, active_secondaries, unconverged);
  EXPECT_GT(active_secondaries, 200);
  EXPECT_LT(unconverged, steps / 100);
}

// The solver's geometric extrapolation (model.options.contact_extrapolation) reaches the same
// answer as plain sweeps, sooner: the robots walk randomly on rough ground (as the throughput
// bench, where the slowly converging steps are a kneeling robot's feet and shanks), and each
// step is also taken from the same state without it. On the steps that the plain sweeps take 15
// or more to converge, the extrapolated solve converges too, in fewer sweeps in all, and the
// velocities agree to what the stopping test leaves open (a sweep converging at a ratio near 1
// stops up to tolerance / (1 - ratio) short of its limit).
TEST(ContactTest, ExtrapolationReachesTheSameVelocitiesInFewerSweeps) {
  Model with = robots::AnymalC();
  Model plain = with;
  plain.options.contact_extrapolation = false;
  ASSERT_TRUE(with.options.contact_extrapolation);  // the default
  const terrains::Heightfield terrain = Hardest(terrains::TerrainType::kRough, 5);
  std::mt19937_64 rng(17);
  int slow = 0;
  long sweeps_plain = 0, sweeps_with = 0;
  double worst = 0.0;
  for (int robot = 0; robot < 8; ++robot) {
    Data d = StandingRobot(with, terrain, 0.4 * (robot % 4) - 0.6, 0.8 * (robot / 4) - 0.4);
    for (int i = 0; i < 2000; ++i) {
      if (i % 4 == 0) RandomTargets(with, &rng, &d);
      Data reference = d;
      Step(plain, terrain, &reference);
      Step(with, terrain, &d);
      if (reference.solver.iterations < 15 ||
          reference.solver.residual > plain.options.contact_tolerance) {
        continue;
      }
      ++slow;
      ASSERT_LE(d.solver.residual, with.options.contact_tolerance)
          << "robot " << robot << " step " << i;
      sweeps_plain += reference.solver.iterations;
      sweeps_with += d.solver.iterations;
      const double error = (d.v - reference.v).cwiseAbs().maxCoeff();
      worst = std::max(worst, error);
      EXPECT_LT(error, 1e-4) << "robot " << robot << " step " << i << ": "
                             << reference.solver.iterations << " plain sweeps, "
                             << d.solver.iterations << " extrapolated";
      d = reference;  // go on from the plain solve, so that both see the same states
    }
  }
  std::printf(
      "%d slow steps: %ld plain sweeps, %ld extrapolated; largest velocity difference %.2e\n", slow,
      sweeps_plain, sweeps_with, worst);
  EXPECT_GT(slow, 50);
  EXPECT_LT(sweeps_with, 0.8 * sweeps_plain);
}

// Wherever the plain sweeps converge, the extrapolated solve converges too: an extrapolation
// chain that has not halved the residual within its check is taken back, and a solve that
// stalls after extrapolating is done again from the start without extrapolation
// (engine/step.cc). Robots walk randomly on rough and stair tiles (as the
// throughput bench; reset when fallen) and each step is also taken from the same state without
// extrapolation. Before the chain check (contact_solver.cc, kExtrapolationCheckSweeps) and the
// second solve, 0-9 steps in 80k whose plain sweeps converge (mostly in 11-50) ended at 3e-6 -
// 1.7 N s after all the sweeps.
TEST(ContactTest, ExtrapolatedSolvesConvergeWhereverThePlainSweepsDo) {
  Model with = robots::AnymalC();
  Model plain = with;
  plain.options.contact_extrapolation = false;
  int checked = 0, fallbacks = 0, converged_fallbacks = 0, extrapolated = 0;
  for (terrains::TerrainType type :
       {terrains::TerrainType::kRough, terrains::TerrainType::kStairsUp}) {
    const terrains::Heightfield terrain = Hardest(type, 11);
    std::mt19937_64 rng(23);
    std::uniform_real_distribution<double> spot(-2.0, 2.0);
    for (int robot = 0; robot < 40; ++robot) {
      const double dx = spot(rng), dy = spot(rng);
      Data d = StandingRobot(with, terrain, dx, dy);
      for (int i = 0; i < 2000; ++i) {
        const Mat3 R = BaseRotation(d.q);
        if (d.q[2] - terrain.Height(d.q[0], d.q[1]) < 0.2 || R(2, 2) < 0.5) {
          d = StandingRobot(with, terrain, dx, dy);
        }
        if (i % 4 == 0) RandomTargets(with, &rng, &d);
        Data reference = d;
        Step(plain, terrain, &reference);
        Step(with, terrain, &d);
        const bool converged = d.solver.residual <= with.options.contact_tolerance;
        if (d.solver.extrapolations > 0 || d.solver.fell_back) ++extrapolated;
        if (d.solver.fell_back) {
          ++fallbacks;
          if (converged) ++converged_fallbacks;
        }
        if (reference.solver.residual <= plain.options.contact_tolerance) {
          ++checked;
          ASSERT_TRUE(converged) << terrains::TerrainTypeName(type) << " robot " << robot
                                 << " step " << i << ": plain " << reference.solver.iterations
                                 << " sweeps, extrapolated " << d.solver.iterations << ", residual "
                                 << d.solver.residual;
        }
        d = reference;  // go on from the plain solve, so that both see the same states
      }
    }
  }
  std::printf(
      "%d steps converged plainly, %d extrapolated, %d solved again (%d of them converged)\n",
      checked, extrapolated, fallbacks, converged_fallbacks);
  EXPECT_GT(extrapolated, 1000);
}

// SolveConstraints returns the velocity change from the sums its sweeps accumulate
// (SolveMassMatrixFromForward): it must equal H^-1 J^T lambda formed from the blocks' own rows
// and impulses, on the contact sets of rough and stair terrain (foot groups and joint limits
// included).
TEST(ContactTest, SolverVelocityChangeIsTheSolveOfItsImpulses) {
  const Model model = robots::AnymalC();
  int checked = 0;
  double worst = 0.0;
  for (terrains::TerrainType type :
       {terrains::TerrainType::kRough, terrains::TerrainType::kStairsUp}) {
    const terrains::Heightfield terrain = Hardest(type, 3);
    std::mt19937_64 rng(5);
    for (int robot = 0; robot < 4; ++robot) {
      Data d = StandingRobot(model, terrain, 0.4 * robot - 0.6, 0.0);
      for (int i = 0; i < 400; ++i) {
        if (i % 4 == 0) RandomTargets(model, &rng, &d);
        Step(model, terrain, &d);
        if (i % 5 != 0 || d.contacts.count == 0) continue;
        // The last step's kinematics, factorisation and contacts, solved again for a free
        // velocity that gravity and the bias forces (no motors) pull into the terrain, so that
        // the impulses are of a step's size.
        const VecV v_free = d.v - model.options.dt * SolveMassMatrix(d.factor, d.bias);
        BuildConstraints(model, v_free, &d);
        const VecV dv = SolveConstraints(model, &d);
        VecV impulse = VecV::Zero();
        for (int b = 0; b < d.solver.num_blocks; ++b) {
          const ConstraintBlock& blk = d.solver.blocks[b];
          impulse.head<6>() += blk.Jb.transpose() * blk.lambda;
          if (blk.leg >= 0) impulse.segment<3>(6 + 3 * blk.leg) += blk.Jl.transpose() * blk.lambda;
        }
        const VecV expected = SolveMassMatrix(d.factor, impulse);
        const double error = (dv - expected).norm() / std::max(expected.norm(), 1e-12);
        worst = std::max(worst, error);
        ++checked;
        ASSERT_LT(error, 1e-10) << terrains::TerrainTypeName(type) << " robot " << robot << " step "
                                << i << ": " << dv.transpose() << " vs " << expected.transpose();
      }
    }
  }
  std::printf("%d solves checked, largest relative difference %.2e\n", checked, worst);
  EXPECT_GT(checked, 500);
}

// Check 6: determinism. The same run twice gives identical bits, and many robots stepped on 1 and
// on 2 threads give identical bits.
std::vector<VecQ> RunRobots(const Model& model, const terrains::Heightfield& terrain, int robots,
                            int threads) {
  std::vector<Data> data;
  std::vector<std::mt19937_64> rngs;
  for (int r = 0; r < robots; ++r) {
    data.push_back(StandingRobot(model, terrain, 0.5 * (r % 4) - 1.0, 0.5 * (r / 4) - 1.0));
    rngs.emplace_back(100 + r);
  }
  oneapi::tbb::task_arena arena(threads);
  arena.execute([&] {
    oneapi::tbb::parallel_for(0, robots, [&](int r) {
      for (int i = 0; i < 200; ++i) {
        if (i % 4 == 0) RandomTargets(model, &rngs[r], &data[r]);
        Step(model, terrain, &data[r]);
      }
    });
  });
  std::vector<VecQ> out;
  for (const Data& d : data) out.push_back(d.q);
  return out;
}

TEST(ContactTest, DeterministicAcrossRunsAndThreads) {
  const Model model = robots::AnymalC();
  terrains::GeneratorParams params;
  params.difficulty = 1.0;
  const terrains::Heightfield rough = terrains::Generate(terrains::TerrainType::kRough, params);
  const std::vector<VecQ> a = RunRobots(model, rough, 16, 1);
  const std::vector<VecQ> b = RunRobots(model, rough, 16, 1);
  const std::vector<VecQ> c = RunRobots(model, rough, 16, 2);
  for (std::size_t r = 0; r < a.size(); ++r) {
    EXPECT_EQ(a[r], b[r]) << "robot " << r;
    EXPECT_EQ(a[r], c[r]) << "robot " << r;
  }
  EXPECT_NE(a[0], a[1]);
}

// The step on flat ground with four feet in contact makes no heap allocation.
TEST(ContactTest, StepWithContactsDoesNotAllocate) {
  const Model model = robots::AnymalC();
  const terrains::Heightfield ground = Flat();
  Data d = StandingRobot(model, ground);
  for (int i = 0; i < 50; ++i) Step(model, ground, &d);
  ASSERT_GT(d.contacts.count, 0);
  const testing::AllocationScope scope;
  for (int i = 0; i < 100; ++i) Step(model, ground, &d);
  EXPECT_EQ(scope.Count(), 0);
}

// On every generated terrain, a robot dropped from 0.3 m under random PD targets, its base box
// and legs hitting the ground (falls included), makes no heap allocation in the step.
TEST(ContactTest, StepOnEveryTerrainDoesNotAllocate) {
  const Model model = robots::AnymalC();
  int body_contacts = 0;
  for (terrains::TerrainType type : terrains::kAllTerrainTypes) {
    terrains::GeneratorParams params;
    params.difficulty = 1.0;
    params.platform_size = 0.0;
    const terrains::Heightfield terrain = terrains::Generate(type, params);
    std::mt19937_64 rng(5);
    Data d = StandingRobot(model, terrain);
    d.q[2] += 0.3;
    const testing::AllocationScope scope;
    for (int i = 0; i < 300; ++i) {
      if (i % 4 == 0) {
        for (int j = 0; j < kNumJoints; ++j) {
          d.q_target[j] =
              std::uniform_real_distribution<double>(model.q_lower[j], model.q_upper[j])(rng);
        }
      }
      Step(model, terrain, &d);
      for (int c = 0; c < d.contacts.count; ++c) body_contacts += d.contacts.contacts[c].shape >= 0;
    }
    EXPECT_EQ(scope.Count(), 0) << terrains::TerrainTypeName(type);
  }
  EXPECT_GT(body_contacts, 0);
}

// A step whose own impulse carries the feet farther than the margin they were detected with: a
// push of 100 kN down on the robot at rest 4 cm above flat ground, its legs made rigid (stiff
// implicit PD, no torque limit), gives 10 m/s within the step, 5 cm of travel, while the margin
// from the feet's speed at the start is the bare 2 cm, so no contact is detected at first. Step
// detects the contacts again with the margins of the solved velocity and solves again: the feet
// stop at the ground. (Without the second detection they end 0.6-1 cm deep.)
TEST(ContactTest, ContactsOutrunWithinTheStepAreDetectedAgain) {
  Model model = robots::AnymalC();
  model.actuator.kp.setConstant(1e5);
  model.actuator.kd.setConstant(1e3);
  model.torque_limit.setConstant(1e9);
  model.velocity_limit.setConstant(1e9);
  const terrains::Heightfield terrain = Flat();
  Data d = StandingRobot(model, terrain);
  d.q[2] += 0.04;
  d.external_force_W = Vec3(0.0, 0.0, -1e5);
  Step(model, terrain, &d);
  EXPECT_TRUE(d.redetected);
  ForwardKinematics(model, &d);
  for (int l = 0; l < kNumLegs; ++l) {
    EXPECT_GT(d.p_WF[l].z() - model.foot_radius, -1e-3) << "leg " << l;
  }
  // An ordinary step needs no second detection.
  Data rest = StandingRobot(model, terrain);
  Step(model, terrain, &rest);
  EXPECT_FALSE(rest.redetected);
}

// External pushes move the base as F = m a in free flight.
TEST(ContactTest, ExternalForceAcceleratesCentreOfMass) {
  Model model = robots::AnymalC();
  model.options.gravity.setZero();
  Data d(model);
  d.external_force_W = Vec3(50.0, -20.0, 10.0);
  const VecQ q0 = d.q;
  Step(model, &d);
  // Linear momentum change = F dt (internal PD forces cancel), at the configuration the impulse
  // was applied in.
  d.q = q0;
  ForwardKinematics(model, &d);
  Vec3 momentum = Vec3::Zero();
  for (int b = 0; b < kNumBodies; ++b) {
    momentum += d.X_WB[b].Act(model.inertia[b] * d.v_body[b]).lin;
  }
  EXPECT_LT((momentum - d.external_force_W * model.options.dt).norm(), 1e-9);
}

// Joint limits hold: a joint driven past its limit stops there.
// A foot in a slot 10 cm wide (a pit beside a stepping stone) overlapping one wall by 6.4 mm,
// the other wall 4.6 cm away and within its speed-widened detection margin: the two normal rows
// are opposite (the matrix of their pair is singular). Position correction pushes the foot out of
// the first wall at the recovery rate; the gap on the other side may close, by no more than it
// is. (Held to zero approach, no push fits both rows and the singular pair's solve gave two huge
// cancelling pushes: a foot was thrown 3 cm into the wall in one step.)
TEST(ContactTest, PositionCorrectionPushesAFootOutOfOneWallOfASlot) {
  Model model = robots::AnymalC();
  model.options.gravity.setZero();
  Data d = StandingRobot(model, Flat());
  d.q[2] += 1.0;  // in the air: only the contacts set below
  ForwardKinematics(model, &d);
  BiasForces(model, &d);
  MassMatrix(model, &d);
  ASSERT_TRUE(FactorMassMatrix(d.M, VecJ::Zero(), &d.factor));
  const Vec3 c = d.p_WF[0];
  const double r = model.foot_radius, depth = 0.0064, gap = 0.0464;
  const int shank = kJointsPerLeg;  // leg 0's last body carries the foot
  d.contacts.Clear();
  d.contacts.Add({shank, 0, -1, c - r * Vec3::UnitX(), Vec3::UnitX(), depth});
  d.contacts.Add({shank, 0, -1, c + r * Vec3::UnitX(), -Vec3::UnitX(), -gap});
  BuildConstraints(model, d.v, &d);
  ASSERT_EQ(d.solver.blocks[0].num_secondaries, 1);
  SolveConstraints(model, &d);
  const VecV v_pos = PositionCorrection(model, d);
  Eigen::Matrix<double, 3, 6> Jb;
  Mat3 Jl;
  PointJacobian(model, d, shank, c, &Jb, &Jl);
  const Vec3 v_foot = Jb * v_pos.head<6>() + Jl * v_pos.segment<3>(6);
  const double dt = model.options.dt;
  const double recovery =
      model.options.penetration_recovery * (depth - model.options.penetration_slop) / dt;
  std::printf("foot in a slot: pseudo-velocity along the wall normal %.6f m/s (target %.6f)\n",
              v_foot.x(), recovery);
  EXPECT_NEAR(v_foot.x(), recovery, 1e-9);
  EXPECT_LT(v_foot.x() * dt, gap);
}

// Joint-limit blocks follow the contact blocks, in slots that held other blocks the step before:
// nothing of a contact's grouping (a foot's secondary, a foot group's or leg group's primary) may
// carry over. A slot left marked as a secondary was skipped by the sweeps, so the limit did not
// hold in that step.
TEST(ContactTest, JointLimitBlockInheritsNoGroupingFromItsSlot) {
  Model model = robots::AnymalC();
  model.options.gravity.setZero();
  for (int stale = 0; stale < 3; ++stale) {
    Data d(model);
    ConstraintBlock& slot = d.solver.blocks[0];  // as a grouped step leaves it
    if (stale == 0) slot.primary = 1;
    if (stale == 1) slot.group_primary = 1;
    if (stale == 2) slot.num_group_bodies = 1;
    d.q[7] = model.q_upper[0] - 1e-3;  // LF_HAA just inside its upper limit, moving out fast
    d.v[6] = 5.0;
    d.q_target = d.q.tail<kNumJoints>();
    Step(model, &d);
    EXPECT_EQ(d.solver.num_blocks, 1) << stale;
    EXPECT_LE(d.q[7], model.q_upper[0] + 1e-9) << stale;
    EXPECT_LT(d.joint_limit_torque[0], 0.0) << stale;
  }
}

TEST(ContactTest, JointLimitsHold) {
  Model model = robots::AnymalC();
  model.options.gravity.setZero();
  Data d(model);
  d.q_target[0] = model.q_upper[0] + 1.0;  // LF_HAA upper limit 0.49
  for (int i = 0; i < 200; ++i) Step(model, &d);
  EXPECT_LE(d.q[7], model.q_upper[0] + 1e-3);
  EXPECT_GT(d.q[7], model.q_upper[0] - 1e-2);
  EXPECT_LT(d.joint_limit_torque[0], 0.0);
}

}  // namespace
}  // namespace springbok::engine
