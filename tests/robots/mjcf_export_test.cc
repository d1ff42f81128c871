// MJCF export, read back by MuJoCo itself (Debian libmujoco): the same mass matrix and bias
// forces for random states, the same terrain heights, and clear errors on unwritable paths.
#include "robots/mjcf_export.h"

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <system_error>

#include "engine/crba.h"
#include "engine/kinematics.h"
#include "engine/rnea.h"
#include "robots/anymal_c.h"
#include "terrains/generators.h"
#include "tests/support/random_state.h"

namespace springbok::robots {
namespace {

using engine::kNv;
using engine::MatV;
using engine::VecV;

struct MjDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using MjModelPtr = std::unique_ptr<mjModel, MjDeleter>;
using MjDataPtr = std::unique_ptr<mjData, MjDeleter>;

// A fresh folder under the system's temporary directory, removed with what it holds when the
// test ends (the name carries the process id, so that concurrent runs do not collide).
class TempDir {
 public:
  explicit TempDir(const std::string& name)
      : path_(std::filesystem::temp_directory_path() /
              ("springbok_mjcf_" + name + "_" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  std::filesystem::path operator/(const std::string& file) const { return path_ / file; }

 private:
  std::filesystem::path path_;
};

MjModelPtr Load(const std::string& xml_path) {
  char error[1000] = "";
  MjModelPtr m(mj_loadXML(xml_path.c_str(), nullptr, error, sizeof(error)));
  EXPECT_NE(m, nullptr) << "MuJoCo could not load " << xml_path << ": " << error;
  return m;
}

double RelativeError(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / b.norm();
}

// MuJoCo's free joint has qvel = [v_WB in W, w_B, qd] where ours is [v_B, w_B, qd]:
// qvel = T v with T = blockdiag(R_WB, I, I). Then M_ours = T^T M_mj T, and since
// d(qvel)/dt = T vdot + (dT/dt) v with (dT/dt) v = (R_WB (w_B x v_B), 0, 0),
// bias_ours = T^T (bias_mj + M_mj (dT/dt) v).
TEST(MjcfExportTest, MuJoCoAgreesOnMassMatrixAndBiasForces) {
  const engine::Model model = AnymalC();
  const TempDir dir("dynamics");
  const std::string xml = (dir / "anymal_c.xml").string();
  WriteMjcf(model, nullptr, xml);
  MjModelPtr m = Load(xml);
  ASSERT_NE(m, nullptr);
  ASSERT_EQ(m->nq, engine::kNq);
  ASSERT_EQ(m->nv, kNv);
  ASSERT_EQ(m->nu, engine::kNumJoints);
  MjDataPtr d(mj_makeData(m.get()));

  std::mt19937_64 rng(11);
  double worst_m = 0.0, worst_b = 0.0;
  for (int trial = 0; trial < 50; ++trial) {
    engine::Data ours(model);
    ours.q = testing::RandomConfiguration(model, &rng);
    ours.v = testing::RandomVelocity(&rng);
    engine::ForwardKinematics(model, &ours);
    engine::MassMatrix(model, &ours);
    engine::BiasForces(model, &ours);

    const engine::Mat3 R = engine::BaseRotation(ours.q);
    MatV T = MatV::Identity();
    T.topLeftCorner<3, 3>() = R;
    const VecV qvel = T * ours.v;
    for (int i = 0; i < engine::kNq; ++i) d->qpos[i] = ours.q[i];
    for (int i = 0; i < kNv; ++i) d->qvel[i] = qvel[i];
    mj_forward(m.get(), d.get());
    MatV M_mj;
    Eigen::Matrix<double, kNv, kNv, Eigen::RowMajor> dense;
    mj_fullM(m.get(), dense.data(), d->qM);
    M_mj = dense;
    VecV bias_mj;
    for (int i = 0; i < kNv; ++i) bias_mj[i] = d->qfrc_bias[i];

    VecV Tdot_v = VecV::Zero();
    Tdot_v.head<3>() = R * ours.v.segment<3>(3).cross(ours.v.head<3>());
    const MatV M_expected = T.transpose() * M_mj * T;
    const VecV bias_expected = T.transpose() * (bias_mj + M_mj * Tdot_v);
    worst_m = std::max(worst_m, RelativeError(ours.M, M_expected));
    worst_b = std::max(worst_b, RelativeError(ours.bias, bias_expected));
  }
  std::printf("springbok vs MuJoCo %s, 50 random states: worst relative error M %.3g, bias %.3g\n",
              mj_versionString(), worst_m, worst_b);
  EXPECT_LT(worst_m, 1e-8);
  EXPECT_LT(worst_b, 1e-8);
}

// The exported actuators are our PD: MuJoCo's actuator force equals kp (q* - q) - kd qd, clamped.
TEST(MjcfExportTest, ActuatorsArePdWithTorqueLimit) {
  const engine::Model model = AnymalC();
  const TempDir dir("actuators");
  const std::string xml = (dir / "anymal_c.xml").string();
  WriteMjcf(model, nullptr, xml);
  MjModelPtr m = Load(xml);
  ASSERT_NE(m, nullptr);
  MjDataPtr d(mj_makeData(m.get()));
  std::mt19937_64 rng(5);
  const engine::VecQ q = testing::RandomConfiguration(model, &rng);
  const VecV v = testing::RandomVelocity(&rng);
  for (int i = 0; i < engine::kNq; ++i) d->qpos[i] = q[i];
  for (int i = 0; i < kNv; ++i) d->qvel[i] = v[i];
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  engine::VecJ target;
  for (int j = 0; j < engine::kNumJoints; ++j) d->ctrl[j] = target[j] = u(rng);
  mj_forward(m.get(), d.get());
  for (int j = 0; j < engine::kNumJoints; ++j) {
    const double pd =
        model.actuator.kp[j] * (target[j] - q[7 + j]) - model.actuator.kd[j] * v[6 + j];
    const double expected = std::clamp(pd, -model.torque_limit[j], model.torque_limit[j]);
    EXPECT_NEAR(d->actuator_force[j], expected, 1e-9) << model.joint_names[j];
  }
}

// The heightfield MuJoCo builds from the exported elevation file has our vertex heights at our
// vertex positions (rays cast down onto grid vertices, where MuJoCo's triangles meet them).
TEST(MjcfExportTest, HeightfieldMatchesTerrainAtVertices) {
  const engine::Model model = AnymalC();
  terrains::GeneratorParams params;
  params.difficulty = 1.0;
  const terrains::Heightfield terrain = terrains::Generate(terrains::TerrainType::kRough, params);
  ASSERT_GT(terrain.max_height(), terrain.min_height());
  const TempDir dir("terrain");
  const std::string xml = (dir / "rough.xml").string();
  WriteMjcf(model, &terrain, xml);
  EXPECT_TRUE(std::filesystem::exists(dir / "rough.hfield.bin"));
  MjModelPtr m = Load(xml);
  ASSERT_NE(m, nullptr);
  ASSERT_EQ(m->nhfield, 1);
  MjDataPtr d(mj_makeData(m.get()));
  d->qpos[2] = 50.0;  // robot far above the terrain, out of the rays' way
  mj_forward(m.get(), d.get());
  const int terrain_geom = mj_name2id(m.get(), mjOBJ_GEOM, "terrain");
  ASSERT_GE(terrain_geom, 0);
  std::mt19937_64 rng(2);
  std::uniform_int_distribution<int> ui(1, terrain.nx() - 2), uj(1, terrain.ny() - 2);
  const double range = terrain.max_height() - terrain.min_height();
  for (int n = 0; n < 200; ++n) {
    const int i = ui(rng), j = uj(rng);
    const Eigen::Vector2d p = terrain.VertexPosition(i, j);
    const mjtNum start[3] = {p.x(), p.y(), terrain.max_height() + 1.0};
    const mjtNum down[3] = {0.0, 0.0, -1.0};
    int geom = -1;
    const mjtNum dist = mj_ray(m.get(), d.get(), start, down, nullptr, 1, -1, &geom);
    ASSERT_EQ(geom, terrain_geom) << "vertex " << i << ", " << j;
    // MuJoCo stores the elevation as float32, normalised to the terrain's range.
    EXPECT_NEAR(start[2] - dist, terrain.VertexHeight(i, j), 1e-6 * (1.0 + range))
        << "vertex " << i << ", " << j;
  }
}

TEST(MjcfExportTest, FlatTerrainIsAPlaneAndBadPathThrows) {
  const engine::Model model = AnymalC();
  terrains::GeneratorParams params;
  const terrains::Heightfield flat = terrains::Generate(terrains::TerrainType::kFlat, params);
  const std::string text = MjcfString(model, &flat);
  EXPECT_NE(text.find("type=\"plane\""), std::string::npos);
  EXPECT_EQ(text.find("hfield"), std::string::npos);
  try {
    WriteMjcf(model, &flat, "/nonexistent_dir_springbok/robot.xml");
    ADD_FAILURE() << "wrote into a missing folder";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent_dir_springbok/robot.xml"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace springbok::robots
