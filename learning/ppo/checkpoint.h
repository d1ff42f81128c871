// Versioned binary checkpoint files with a checksum, written atomically.
//
// File layout (little-endian, as written by the host):
//   offset 0   8 bytes  magic "SPRBKCKP"
//          8   u32      format version (kCheckpointVersion)
//         12   u32      0 (reserved)
//         16   u64      payload size in bytes
//         24   u64      FNV-1a 64-bit hash of the payload
//         32   payload  a sequence of fields written by CheckpointWriter
// Each field is a u32 tag (kind of value) followed by its data; arrays carry their length. The
// reader checks every tag and length, so a payload that does not match the expected layout is
// reported with the name of the field being read.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <string_view>

#include "learning/nn/types.h"

namespace springbok::ppo {

inline constexpr std::uint32_t kCheckpointVersion = 1;

/// FNV-1a, 64 bit, of bytes.
std::uint64_t Fnv1a64(std::string_view bytes);

/// Writes header + payload to `path` atomically: to "<path>.tmp", flushed and closed, then renamed
/// over `path`. Throws std::runtime_error naming the file on any I/O failure (and removes the
/// temporary file).
void WriteCheckpointFile(const std::string& path, const std::string& payload);

/// Reads and validates a checkpoint file; returns its payload. Throws std::runtime_error naming
/// the file and what is wrong: missing, truncated, not a checkpoint, wrong version, checksum.
std::string ReadCheckpointFile(const std::string& path);

/// Appends typed fields to a payload.
class CheckpointWriter {
 public:
  void U64(std::uint64_t v);
  void I64(std::int64_t v);
  void F64(double v);
  void F32(float v);
  void Bytes(std::string_view v);
  void Floats(const float* v, std::int64_t n);
  void Doubles(const double* v, std::int64_t n);
  void Ints(const std::vector<int>& v);
  void Rng(const std::mt19937_64& rng);
  const std::string& payload() const { return payload_; }

 private:
  void Tag(std::uint32_t tag);
  void Raw(const void* data, std::size_t n);
  std::string payload_;
};

/// Reads fields in the order they were written. Every read names its field; a mismatch throws
/// std::runtime_error "checkpoint '<file>': field '<name>': <what>".
class CheckpointReader {
 public:
  CheckpointReader(std::string file, std::string payload);
  std::uint64_t U64(const char* name);
  std::int64_t I64(const char* name);
  double F64(const char* name);
  float F32(const char* name);
  std::string Bytes(const char* name);
  /// Reads an array that must have exactly n entries.
  void Floats(const char* name, float* v, std::int64_t n);
  void Doubles(const char* name, double* v, std::int64_t n);
  std::vector<int> Ints(const char* name);
  void Rng(const char* name, std::mt19937_64* rng);
  /// Throws if bytes are left over.
  void ExpectEnd();
  /// Throws "checkpoint '<file>': <what>".
  [[noreturn]] void Fail(const std::string& what) const;

 private:
  void Tag(const char* name, std::uint32_t tag);
  void Raw(const char* name, void* data, std::size_t n);
  std::int64_t Length(const char* name);
  std::string file_;
  std::string payload_;
  std::size_t pos_ = 0;
};

}  // namespace springbok::ppo
