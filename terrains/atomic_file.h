// Atomic file writing: write `path`.tmp, then rename it over `path`, so that a failed or
// interrupted write never leaves a half-written file and never destroys the previous one. Lives in
// terrains/, the bottom library, so that every folder can use it.
#pragma once

#include <fstream>
#include <string>

namespace springbok::terrains {

/// Opens `path`.tmp for binary writing; throws std::runtime_error naming the path on failure.
std::ofstream OpenAtomic(const std::string& path);

/// Flushes and closes `out` (opened by OpenAtomic(path)) and renames `path`.tmp over `path`;
/// removes the temporary and throws std::runtime_error naming the path on failure.
void CommitAtomic(std::ofstream* out, const std::string& path);

}  // namespace springbok::terrains
