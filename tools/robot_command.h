// The robot a command simulates (--robot <file.urdf>, default the built-in ANYmal C), and the
// `springbok robot` / `springbok mjcf` subcommands that show and export it.
#pragma once

#include <cstdint>
#include <string>

#include "engine/model.h"

namespace springbok::tools {

/// The built-in ANYmal C for an empty path, else the URDF at `urdf_path` (robots::ImportUrdf;
/// throws its error, which names the file and what is wrong).
engine::Model LoadRobot(const std::string& urdf_path);

/// Prints what LoadRobot(urdf_path) gives: bodies with their lumped masses and centres of mass,
/// total mass, joints with limits and standing pose, foot radius, standing height, collision
/// shapes.
int RunRobot(const std::string& urdf_path);

/// Writes the robot (and the terrain, "" for none) as MJCF for MuJoCo to `out`.
int RunMjcf(const std::string& urdf_path, const std::string& terrain_spec, std::uint64_t seed,
            const std::string& out);

}  // namespace springbok::tools
