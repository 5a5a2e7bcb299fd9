// Picks the build of the bond batch for this CPU (see bond_batch.cpp), once.
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "bond_batch.h"

namespace rubble {

namespace {
bool cpu_has_avx512() {
#if defined(RUBBLE_HAVE_AVX512_BATCH)
  static const bool ok = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
                         __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw") &&
                         __builtin_cpu_supports("avx512cd");
  return ok;
#else
  return false;
#endif
}
bool cpu_has_avx2() {
#if defined(RUBBLE_HAVE_AVX2_BATCH)
  // x86-64-v3 as GCC compiles for it: AVX2, FMA, BMI1/2, F16C, LZCNT (abm), MOVBE.
  static const bool ok = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
                         __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2") &&
                         __builtin_cpu_supports("f16c") && __builtin_cpu_supports("abm") &&
                         __builtin_cpu_supports("movbe");
  return ok;
#else
  return false;
#endif
}

// The widest build this CPU runs, unless RUBBLE_BATCH_ISA names another one it can run (for
// benchmarks and tests); a name it cannot run is reported once and ignored.
BatchFn choose() {
  const char* want = std::getenv("RUBBLE_BATCH_ISA");
  if (want && *want) {
    if (BatchFn f = bond_batch_build(want)) return f;
    std::fprintf(stderr, "rubble: RUBBLE_BATCH_ISA=%s is not a build this binary and CPU run "
                 "(baseline, avx2, avx512); using the default\n", want);
  }
  if (BatchFn f = bond_batch_build("avx512")) return f;
  if (BatchFn f = bond_batch_build("avx2")) return f;
  return &bond_batch_base;
}
BatchFn chosen() {
  static const BatchFn f = choose();
  return f;
}
}  // namespace

BatchFn bond_batch_build(const char* isa) {
  if (!std::strcmp(isa, "baseline")) return &bond_batch_base;
#if defined(RUBBLE_HAVE_AVX2_BATCH)
  if (!std::strcmp(isa, "avx2") && cpu_has_avx2()) return &bond_batch_avx2;
#endif
#if defined(RUBBLE_HAVE_AVX512_BATCH)
  if (!std::strcmp(isa, "avx512") && cpu_has_avx512()) return &bond_batch_avx512;
#endif
  return nullptr;
}

int bond_batch(const BatchIn& in, bool uniform, bool damping) { return chosen()(in, uniform, damping); }

const char* bond_batch_isa() {
  const BatchFn f = chosen();
  if (f == bond_batch_build("avx512")) return "avx512";
  if (f == bond_batch_build("avx2")) return "avx2";
  return "baseline";
}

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
