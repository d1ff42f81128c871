#include "learning/ppo/checkpoint.h"

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace springbok::ppo {
namespace {

constexpr char kMagic[8] = {'S', 'P', 'R', 'B', 'K', 'C', 'K', 'P'};
constexpr std::size_t kHeaderBytes = 32;

// Field tags.
enum : std::uint32_t {
  kTagU64 = 1,
  kTagI64 = 2,
  kTagF64 = 3,
  kTagF32 = 4,
  kTagBytes = 5,
  kTagFloats = 6,
  kTagDoubles = 7,
  kTagInts = 8,
  kTagRng = 9,
};

std::runtime_error FileError(const std::string& path, const std::string& what) {
  return std::runtime_error("checkpoint '" + path + "': " + what);
}

std::string Hex(std::uint64_t v) {
  char buf[19];
  std::snprintf(buf, sizeof(buf), "0x%016llx", static_cast<unsigned long long>(v));
  return buf;
}

}  // namespace

std::uint64_t Fnv1a64(std::string_view bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

void WriteCheckpointFile(const std::string& path, const std::string& payload) {
  std::string header(kHeaderBytes, '\0');
  const std::uint32_t version = kCheckpointVersion, reserved = 0;
  const std::uint64_t size = payload.size(), hash = Fnv1a64(payload);
  std::memcpy(header.data(), kMagic, 8);
  std::memcpy(header.data() + 8, &version, 4);
  std::memcpy(header.data() + 12, &reserved, 4);
  std::memcpy(header.data() + 16, &size, 8);
  std::memcpy(header.data() + 24, &hash, 8);
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) throw FileError(path, "cannot open '" + tmp + "' for writing");
  const bool written = std::fwrite(header.data(), 1, header.size(), f) == header.size() &&
                       std::fwrite(payload.data(), 1, payload.size(), f) == payload.size() &&
                       std::fflush(f) == 0;
  const bool closed = std::fclose(f) == 0;
  if (!written || !closed) {
    std::remove(tmp.c_str());
    throw FileError(path, "writing '" + tmp + "' failed (disk full?)");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw FileError(path, "renaming '" + tmp + "' failed: " + ec.message());
  }
}

std::string ReadCheckpointFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "cannot open for reading");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.size() < kHeaderBytes) {
    throw FileError(path, "truncated: " + std::to_string(bytes.size()) +
                              " bytes, shorter than the " + std::to_string(kHeaderBytes) +
                              "-byte header");
  }
  if (std::memcmp(bytes.data(), kMagic, 8) != 0) {
    throw FileError(path, "not a springbok checkpoint (bad magic)");
  }
  std::uint32_t version;
  std::uint64_t size, hash;
  std::memcpy(&version, bytes.data() + 8, 4);
  std::memcpy(&size, bytes.data() + 16, 8);
  std::memcpy(&hash, bytes.data() + 24, 8);
  if (version != kCheckpointVersion) {
    throw FileError(path, "format version " + std::to_string(version) +
                              ", but this build reads version " +
                              std::to_string(kCheckpointVersion));
  }
  const std::uint64_t have = bytes.size() - kHeaderBytes;
  if (have != size) {
    throw FileError(path, (have < size ? "truncated: " : "trailing bytes: ") +
                              std::string("header says ") + std::to_string(size) +
                              " payload bytes, file has " + std::to_string(have));
  }
  std::string payload = bytes.substr(kHeaderBytes);
  const std::uint64_t computed = Fnv1a64(payload);
  if (computed != hash) {
    throw FileError(path, "checksum mismatch (stored " + Hex(hash) + ", computed " + Hex(computed) +
                              "): the file is corrupted");
  }
  return payload;
}

void CheckpointWriter::Tag(std::uint32_t tag) { Raw(&tag, sizeof(tag)); }
void CheckpointWriter::Raw(const void* data, std::size_t n) {
  payload_.append(static_cast<const char*>(data), n);
}
void CheckpointWriter::U64(std::uint64_t v) { Tag(kTagU64), Raw(&v, sizeof(v)); }
void CheckpointWriter::I64(std::int64_t v) { Tag(kTagI64), Raw(&v, sizeof(v)); }
void CheckpointWriter::F64(double v) { Tag(kTagF64), Raw(&v, sizeof(v)); }
void CheckpointWriter::F32(float v) { Tag(kTagF32), Raw(&v, sizeof(v)); }
void CheckpointWriter::Bytes(std::string_view v) {
  Tag(kTagBytes);
  const std::int64_t n = static_cast<std::int64_t>(v.size());
  Raw(&n, sizeof(n));
  Raw(v.data(), v.size());
}
void CheckpointWriter::Floats(const float* v, std::int64_t n) {
  Tag(kTagFloats);
  Raw(&n, sizeof(n));
  Raw(v, sizeof(float) * n);
}
void CheckpointWriter::Doubles(const double* v, std::int64_t n) {
  Tag(kTagDoubles);
  Raw(&n, sizeof(n));
  Raw(v, sizeof(double) * n);
}
void CheckpointWriter::Ints(const std::vector<int>& v) {
  Tag(kTagInts);
  const std::int64_t n = static_cast<std::int64_t>(v.size());
  Raw(&n, sizeof(n));
  Raw(v.data(), sizeof(int) * v.size());
}
void CheckpointWriter::Rng(const std::mt19937_64& rng) {
  std::ostringstream s;
  s << rng;
  Tag(kTagRng);
  const std::string text = s.str();
  const std::int64_t n = static_cast<std::int64_t>(text.size());
  Raw(&n, sizeof(n));
  Raw(text.data(), text.size());
}

CheckpointReader::CheckpointReader(std::string file, std::string payload)
    : file_(std::move(file)), payload_(std::move(payload)) {}

void CheckpointReader::Fail(const std::string& what) const { throw FileError(file_, what); }

void CheckpointReader::Raw(const char* name, void* data, std::size_t n) {
  if (payload_.size() - pos_ < n) {
    Fail(std::string("field '") + name + "': payload ends early (needs " + std::to_string(n) +
         " bytes at offset " + std::to_string(pos_) + ", " +
         std::to_string(payload_.size() - pos_) + " left)");
  }
  std::memcpy(data, payload_.data() + pos_, n);
  pos_ += n;
}

void CheckpointReader::Tag(const char* name, std::uint32_t tag) {
  std::uint32_t got;
  Raw(name, &got, sizeof(got));
  if (got != tag) {
    Fail(std::string("field '") + name + "': expected a value of kind " + std::to_string(tag) +
         ", found kind " + std::to_string(got) + " (layout mismatch)");
  }
}

std::int64_t CheckpointReader::Length(const char* name) {
  std::int64_t n;
  Raw(name, &n, sizeof(n));
  if (n < 0 || static_cast<std::uint64_t>(n) > payload_.size()) {
    Fail(std::string("field '") + name + "': bad length " + std::to_string(n));
  }
  return n;
}

std::uint64_t CheckpointReader::U64(const char* name) {
  std::uint64_t v;
  Tag(name, kTagU64);
  Raw(name, &v, sizeof(v));
  return v;
}
std::int64_t CheckpointReader::I64(const char* name) {
  std::int64_t v;
  Tag(name, kTagI64);
  Raw(name, &v, sizeof(v));
  return v;
}
double CheckpointReader::F64(const char* name) {
  double v;
  Tag(name, kTagF64);
  Raw(name, &v, sizeof(v));
  return v;
}
float CheckpointReader::F32(const char* name) {
  float v;
  Tag(name, kTagF32);
  Raw(name, &v, sizeof(v));
  return v;
}
std::string CheckpointReader::Bytes(const char* name) {
  Tag(name, kTagBytes);
  std::string v(Length(name), '\0');
  Raw(name, v.data(), v.size());
  return v;
}
void CheckpointReader::Floats(const char* name, float* v, std::int64_t n) {
  Tag(name, kTagFloats);
  const std::int64_t got = Length(name);
  if (got != n) {
    Fail(std::string("field '") + name + "': " + std::to_string(got) + " entries, expected " +
         std::to_string(n) + " (checkpoint of a different configuration?)");
  }
  Raw(name, v, sizeof(float) * n);
}
void CheckpointReader::Doubles(const char* name, double* v, std::int64_t n) {
  Tag(name, kTagDoubles);
  const std::int64_t got = Length(name);
  if (got != n) {
    Fail(std::string("field '") + name + "': " + std::to_string(got) + " entries, expected " +
         std::to_string(n) + " (checkpoint of a different configuration?)");
  }
  Raw(name, v, sizeof(double) * n);
}
std::vector<int> CheckpointReader::Ints(const char* name) {
  Tag(name, kTagInts);
  std::vector<int> v(Length(name));
  Raw(name, v.data(), sizeof(int) * v.size());
  return v;
}
void CheckpointReader::Rng(const char* name, std::mt19937_64* rng) {
  Tag(name, kTagRng);
  std::string text(Length(name), '\0');
  Raw(name, text.data(), text.size());
  std::istringstream s(text);
  s >> *rng;
  if (!s) Fail(std::string("field '") + name + "': not a valid mt19937_64 state");
}
void CheckpointReader::ExpectEnd() {
  if (pos_ != payload_.size()) {
    Fail(std::to_string(payload_.size() - pos_) + " unread bytes at the end of the payload");
  }
}

}  // namespace springbok::ppo
