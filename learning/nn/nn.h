// learning/nn, the front door: float32 batched networks with hand-written backpropagation.
//   types.h     batch matrix (one row per sample, row-major) and the fixed-partition parallel loop
//   layers.h    dense layer, ELU / tanh / identity activations
//   mlp.h       MLP of any widths
//   gru.h       single and stacked GRU with backpropagation through time and resets
//   adam.h      Adam and global gradient-norm clipping
//   gaussian.h  diagonal Gaussian head with state-independent log std
// Depends on Eigen, TBB and the standard library only.
#pragma once

#include "learning/nn/adam.h"
#include "learning/nn/gaussian.h"
#include "learning/nn/gru.h"
#include "learning/nn/layers.h"
#include "learning/nn/mlp.h"
#include "learning/nn/types.h"
