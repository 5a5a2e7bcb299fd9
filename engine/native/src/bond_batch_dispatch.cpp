// Picks the build of the bond batch for this CPU (see bond_batch.cpp), once.
#include <cstdlib>
#include <cstring>

#include "bond_batch.h"

namespace rubble {

namespace {
bool use_avx512() {
#if defined(RUBBLE_HAVE_AVX512_BATCH)
  static const bool ok = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
                         __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw") &&
                         __builtin_cpu_supports("avx512cd");
  return ok;
#else
  return false;
#endif
}
}  // namespace

int bond_batch(const BatchIn& in, bool uniform, bool damping) {
#if defined(RUBBLE_HAVE_AVX512_BATCH)
  if (use_avx512()) return bond_batch_avx512(in, uniform, damping);
#endif
  return bond_batch_base(in, uniform, damping);
}

const char* bond_batch_isa() { return use_avx512() ? "avx512" : "baseline"; }

bool bond_batch_hw_gather() {
  // Measured on the 1-layer bench sheet (docs/benchmarks/bond_cost.md): on AMD Zen 5 the batch
  // takes 15 % less time with plain loads than with 512-bit gathers; on Intel the gathers win.
  static const bool hw = [] {
    const char* e = std::getenv("RUBBLE_BATCH_GATHER");
    if (e && !std::strcmp(e, "hw")) return true;
    if (e && !std::strcmp(e, "loads")) return false;
#if defined(__x86_64__) || defined(__i386__)
    return !__builtin_cpu_is("amd");
#else
    return false;
#endif
  }();
  return hw;
}

}  // namespace rubble
