#include "terrains/atomic_file.h"

#include <filesystem>
#include <stdexcept>
#include <system_error>

namespace springbok::terrains {

std::ofstream OpenAtomic(const std::string& path) {
  std::ofstream out(path + ".tmp", std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot open '" + path + ".tmp' for writing");
  return out;
}

void CommitAtomic(std::ofstream* out, const std::string& path) {
  out->flush();
  const bool ok = static_cast<bool>(*out);
  out->close();
  std::error_code ec;
  if (!ok) {
    std::filesystem::remove(path + ".tmp", ec);
    throw std::runtime_error("write to '" + path + ".tmp' failed");
  }
  std::filesystem::rename(path + ".tmp", path, ec);
  if (ec) {
    std::filesystem::remove(path + ".tmp", ec);
    throw std::runtime_error("cannot rename '" + path + ".tmp' to '" + path + "': " + ec.message());
  }
}

}  // namespace springbok::terrains
