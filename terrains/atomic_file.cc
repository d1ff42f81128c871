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

AtomicFiles::~AtomicFiles() {
  std::error_code ec;
  for (const auto& f : files_) {
    f->out.close();
    std::filesystem::remove(f->path + ".tmp", ec);
  }
}

std::ofstream& AtomicFiles::Open(const std::string& path) {
  if (std::filesystem::is_directory(path)) {
    throw std::runtime_error("cannot write '" + path + "': it is a directory");
  }
  files_.push_back(std::make_unique<File>(File{path, OpenAtomic(path)}));
  return files_.back()->out;
}

void AtomicFiles::Commit() {
  for (const auto& f : files_) {
    f->out.flush();
    const bool ok = static_cast<bool>(f->out);
    f->out.close();
    if (!ok) throw std::runtime_error("write to '" + f->path + ".tmp' failed");
  }
  // The previous files are moved aside first and put back if any rename fails, so that the set
  // is replaced whole or not at all.
  std::vector<std::string> moved_aside, placed;
  std::error_code ec;
  const auto roll_back = [&](const std::string& why) {
    std::error_code ignored;
    for (const std::string& path : placed) std::filesystem::remove(path, ignored);
    for (const std::string& path : moved_aside) {
      std::filesystem::rename(path + ".old", path, ignored);
    }
    throw std::runtime_error(why + ": " + ec.message() + " (the previous files are kept)");
  };
  for (const auto& f : files_) {
    if (!std::filesystem::exists(f->path)) continue;
    std::filesystem::rename(f->path, f->path + ".old", ec);
    if (ec) roll_back("cannot move '" + f->path + "' aside");
    moved_aside.push_back(f->path);
  }
  for (const auto& f : files_) {
    std::filesystem::rename(f->path + ".tmp", f->path, ec);
    if (ec) roll_back("cannot rename '" + f->path + ".tmp' to '" + f->path + "'");
    placed.push_back(f->path);
  }
  for (const std::string& path : moved_aside) std::filesystem::remove(path + ".old", ec);
  files_.clear();
}

}  // namespace springbok::terrains
