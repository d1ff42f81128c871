// Atomic file writing: write `path`.tmp, then rename it over `path`, so that a failed or
// interrupted write never leaves a half-written file and never destroys the previous one. Lives in
// terrains/, the bottom library, so that every folder can use it.
#pragma once

#include <fstream>
#include <memory>
#include <string>
#include <vector>

namespace springbok::terrains {

/// Opens `path`.tmp for binary writing; throws std::runtime_error naming the path on failure.
std::ofstream OpenAtomic(const std::string& path);

/// Flushes and closes `out` (opened by OpenAtomic(path)) and renames `path`.tmp over `path`;
/// removes the temporary and throws std::runtime_error naming the path on failure.
void CommitAtomic(std::ofstream* out, const std::string& path);

/// A set of files replaced together: each is written to `path`.tmp (opened at once, so that an
/// unwritable location fails before any work), and Commit() renames them into place only after
/// all were written, keeping each previous file under a second name until the last is in place
/// and putting them back if a rename fails. A failure leaves every previous file as it was (a
/// kill during Commit may leave the first files of the set new); the temporaries of an
/// uncommitted set are removed on destruction. A directory at a path is refused.
class AtomicFiles {
 public:
  AtomicFiles() = default;
  AtomicFiles(const AtomicFiles&) = delete;
  AtomicFiles& operator=(const AtomicFiles&) = delete;
  ~AtomicFiles();

  /// Opens `path`.tmp (OpenAtomic) and returns its stream, valid until Commit().
  std::ofstream& Open(const std::string& path);
  /// Flushes and closes every file, then renames each over its path; throws
  /// std::runtime_error naming the file on the first failure.
  void Commit();

 private:
  struct File {
    std::string path;
    std::ofstream out;
  };
  std::vector<std::unique_ptr<File>> files_;
};

}  // namespace springbok::terrains
