// Counts calls of the global operator new in this process, for tests and benchmarks that prove a
// code path does not allocate. Linking this library replaces the global operator new/delete.
#pragma once

#include <cstdint>

namespace springbok::testing {

/// Number of global operator new calls since the program started (all threads).
std::int64_t AllocationCount();

/// Allocations made while an instance is alive: AllocationScope s; ...; s.Count().
class AllocationScope {
 public:
  AllocationScope() : start_(AllocationCount()) {}
  std::int64_t Count() const { return AllocationCount() - start_; }

 private:
  std::int64_t start_;
};

}  // namespace springbok::testing
