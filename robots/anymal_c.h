// The built-in ANYmal C: our rigid-body table written from the public ANYmal C description
// (ANYbotics, BSD-3; see ../shared/reference/anymal_c.urdf), fixed links lumped into their moving
// parent. tools/anymal_c_table.py prints the lumped numbers from that file.
#pragma once

#include "engine/model.h"

namespace springbok::robots {

/// The ANYmal C model: 13 bodies (52.13 kg), joint placements and axes, limits (80 N m, 7.5
/// rad/s), foot spheres of radius 0.03 m, PD gains Kp 80, Kd 2, and the standing pose
/// (HAA 0, HFE +-0.4, KFE -+0.8 for front/hind legs). Validated before it is returned.
engine::Model AnymalC();

/// Standing pose: HAA 0, HFE +0.4 / KFE -0.8 on the front legs, HFE -0.4 / KFE +0.8 on the hind.
engine::VecJ AnymalCStandingPose();

}  // namespace springbok::robots
