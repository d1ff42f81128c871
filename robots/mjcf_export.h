// MJCF export: the same robot (and terrain) for MuJoCo, for side-by-side checks and benchmarks.
//
// Mapping (springbok -> MJCF):
//   base           <body> with a <freejoint>; qpos = [p_WB, quat wxyz, joints] as ours, but
//                  qvel = [v_WB in W, w_B, qd] (ours: v_B in B), so qvel_lin = R_WB v_B.
//   moving body    nested <body pos="p_PJ"> (identity orientation, as our frames at q = 0) with
//                  a <joint type="hinge" axis="..." range="..." damping="..."/>.
//   inertia        <inertial pos="c" quat="..." diaginertia="..."/>, principal axes at the centre
//                  of mass; geoms carry no mass
//                  (compiler inertiafromgeom="false").
//   foot           <geom type="sphere"> at the foot offset in the shank.
//   shapes         capsule -> <geom type="capsule" size="r h">, box -> <geom type="box">, both with
//                  the shape's pose; robot geoms collide with the terrain only, never each other.
//   actuator       <general> per joint, affine bias: tau = kp (ctrl - q) - kd qd, clamped to the
//                  torque limit (forcerange). MuJoCo has no torque-speed envelope: not exported.
//   terrain        flat -> <geom type="plane"> at its height; otherwise an <hfield> (elevation
//                  file in MuJoCo's binary format beside the XML). MuJoCo triangulates each cell
//                  and has no vertical walls, so bilinear cells become two triangles and blocky
//                  cells (stairs, stones) become ramps one cell wide: the same grid, not the
//                  same surface.
//   options        timestep = dt, gravity, elliptic friction cone, friction coefficient.
// Knee springs are not exported (MuJoCo has no cam model): compare rigid robots.
#pragma once

#include <string>

#include "engine/model.h"
#include "terrains/heightfield.h"

namespace springbok::robots {

/// MJCF text of `model` standing on `terrain` (nullptr: no ground). A non-flat terrain refers to
/// its elevation data as `hfield_file` (relative to the XML's folder; see WriteMjcf()). Numbers
/// are written with round-trip precision, so MuJoCo reads exactly our doubles.
std::string MjcfString(const engine::Model& model, const terrains::Heightfield* terrain,
                       const std::string& hfield_file = "terrain.hfield.bin");

/// Writes MjcfString() to `xml_path` and, for a non-flat terrain, the elevation data to
/// `<xml_path without extension>.hfield.bin` (int32 nrow, int32 ncol, float32 heights, row r at
/// y = y_min + r * cell, column c at x = x_min + c * cell). Each file is written atomically;
/// throws std::runtime_error naming the path on failure.
void WriteMjcf(const engine::Model& model, const terrains::Heightfield* terrain,
               const std::string& xml_path);

}  // namespace springbok::robots
