// Composite-rigid-body algorithm for the joint-space mass matrix (Featherstone 2008, Table 6.2).
#pragma once

#include "engine/data.h"
#include "engine/model.h"

namespace springbok::engine {

/// data->M = M(q) (kNv x kNv, symmetric, both triangles filled) from the poses of a prior
/// ForwardKinematics. Its structure: a dense 6x6 base block, 6x3 base-leg blocks and four 3x3
/// leg blocks; leg-leg blocks are exactly zero (not written: they keep the zeros Data's
/// constructor put there, so nothing else may write them).
void MassMatrix(const Model& model, Data* data);

}  // namespace springbok::engine
