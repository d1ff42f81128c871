#include "tools/robot_command.h"

#include <cstdio>
#include <optional>

#include "robots/anymal_c.h"
#include "robots/mjcf_export.h"
#include "robots/standing.h"
#include "robots/urdf_import.h"
#include "terrains/generators.h"
#include "tools/terrain_spec.h"

namespace springbok::tools {

engine::Model LoadRobot(const std::string& urdf_path) {
  return urdf_path.empty() ? robots::AnymalC() : robots::ImportUrdf(urdf_path);
}

int RunRobot(const std::string& urdf_path) {
  const engine::Model model = LoadRobot(urdf_path);
  std::printf("robot '%s' (%s)\n", model.name.c_str(),
              urdf_path.empty() ? "built in" : urdf_path.c_str());
  std::printf("%-14s %10s %30s\n", "body", "mass (kg)", "centre of mass in body (m)");
  for (int b = 0; b < engine::kNumBodies; ++b) {
    const engine::Vec3 c = model.inertia[b].Com();
    const std::string name = b == 0 ? "base" : model.joint_names[b - 1] + " link";
    std::printf("%-14s %10.4f %10.4f %9.4f %9.4f\n", name.c_str(), model.inertia[b].mass, c.x(),
                c.y(), c.z());
  }
  std::printf("total mass %.4f kg (fixed links lumped into their moving parent)\n",
              model.TotalMass());
  std::printf("%-8s %9s %9s %9s %9s %9s %9s\n", "joint", "lower", "upper", "torque", "velocity",
              "damping", "stand");
  for (int j = 0; j < engine::kNumJoints; ++j) {
    std::printf("%-8s %9.3f %9.3f %9.1f %9.2f %9.3f %9.2f\n", model.joint_names[j].c_str(),
                model.q_lower[j], model.q_upper[j], model.torque_limit[j], model.velocity_limit[j],
                model.damping[j], model.q_stand[j]);
  }
  std::printf("foot radius %.4f m, standing height %.4f m (base origin above flat ground)\n",
              model.foot_radius, robots::StandingBaseHeight(model));
  int capsules = 0, boxes = 0;
  for (const engine::CollisionShape& s : model.collision_shapes) {
    (s.type == engine::CollisionShape::Type::kBox ? boxes : capsules)++;
  }
  std::printf("collision: 4 foot spheres, %d capsules, %d boxes\n", capsules, boxes);
  return 0;
}

int RunMjcf(const std::string& urdf_path, const std::string& terrain_spec, std::uint64_t seed,
            const std::string& out) {
  const engine::Model model = LoadRobot(urdf_path);
  std::optional<terrains::Heightfield> terrain;
  if (!terrain_spec.empty()) {
    const TerrainSpec spec = ParseTerrainSpec(terrain_spec);
    terrains::GeneratorParams params;
    params.difficulty = spec.difficulty;
    params.seed = seed;
    terrain = terrains::Generate(spec.type, params);
  }
  robots::WriteMjcf(model, terrain ? &*terrain : nullptr, out);
  std::printf("wrote %s (%s%s)\n", out.c_str(), model.name.c_str(),
              terrain_spec.empty() ? ", no ground" : (", terrain " + terrain_spec).c_str());
  return 0;
}

}  // namespace springbok::tools
