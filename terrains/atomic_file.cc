#include "terrains/atomic_file.h"

#include <unistd.h>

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
  // Each new file is renamed over its path (atomic, so the path always holds a whole file); the
  // previous one is kept under a second name (a hard link, or a copy) until all are in place,
  // and put back if a later one fails, so that the set is replaced whole or not at all.
  const std::string backup_suffix = ".bak-" + std::to_string(::getpid());
  struct Placed {
    std::string path;
    bool had_previous;
  };
  std::vector<Placed> placed;
  std::error_code ec;
  const auto roll_back = [&](const std::string& why) {
    std::error_code ignored;
    for (const Placed& p : placed) {
      if (p.had_previous) {
        std::filesystem::rename(p.path + backup_suffix, p.path, ignored);
      } else {
        std::filesystem::remove(p.path, ignored);
      }
    }
    throw std::runtime_error(why + ": " + ec.message() + " (the previous files are kept)");
  };
  for (const auto& f : files_) {
    const bool had_previous = std::filesystem::exists(f->path);
    if (had_previous) {
      if (std::filesystem::is_directory(f->path)) {
        ec = std::make_error_code(std::errc::is_a_directory);
        roll_back("cannot replace '" + f->path + "'");
      }
      const std::string backup = f->path + backup_suffix;
      std::filesystem::create_hard_link(f->path, backup, ec);
      if (ec) {
        ec.clear();
        std::filesystem::copy_file(f->path, backup,
                                   std::filesystem::copy_options::overwrite_existing, ec);
      }
      if (ec) roll_back("cannot keep a copy of '" + f->path + "'");
    }
    std::filesystem::rename(f->path + ".tmp", f->path, ec);
    if (ec) {
      std::error_code ignored;
      if (had_previous) std::filesystem::remove(f->path + backup_suffix, ignored);
      roll_back("cannot rename '" + f->path + ".tmp' to '" + f->path + "'");
    }
    placed.push_back({f->path, had_previous});
  }
  for (const Placed& p : placed) {
    if (p.had_previous) std::filesystem::remove(p.path + backup_suffix, ec);
  }
  files_.clear();
}

}  // namespace springbok::terrains
