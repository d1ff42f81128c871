#include "tools/terrain_spec.h"

#include <exception>
#include <stdexcept>

namespace springbok::tools {

TerrainSpec ParseTerrainSpec(const std::string& text) {
  const std::size_t colon = text.find(':');
  TerrainSpec spec{terrains::ParseTerrainType(text.substr(0, colon)), 1.0};
  if (colon != std::string::npos) {
    const std::string value = text.substr(colon + 1);
    std::size_t used = 0;
    try {
      spec.difficulty = std::stod(value, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (value.empty() || used != value.size() ||
        !(spec.difficulty >= 0.0 && spec.difficulty <= 1.0)) {
      throw std::invalid_argument("terrain '" + text + "': difficulty '" + value +
                                  "' is not a number in [0, 1]");
    }
  }
  return spec;
}

}  // namespace springbok::tools
