// A terrain named on the command line as "type" or "type:difficulty" (e.g. rough:0.5).
#pragma once

#include <string>

#include "terrains/generators.h"

namespace springbok::tools {

struct TerrainSpec {
  terrains::TerrainType type;
  double difficulty;  // in [0, 1]; 1 when not given
};

/// Parses "type[:difficulty]"; throws std::invalid_argument naming the text and what is wrong.
TerrainSpec ParseTerrainSpec(const std::string& text);

}  // namespace springbok::tools
