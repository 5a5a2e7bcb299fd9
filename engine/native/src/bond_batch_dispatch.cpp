// Picks the build of the bond batch for this CPU (see bond_batch.cpp), once.
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "bond_batch.h"
#include "contact_batch.h"

namespace rubble {

namespace {
#if defined(RUBBLE_HAVE_AVX512_BATCH)
bool cpu_has_avx512() {
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512cd");
}
#endif
#if defined(RUBBLE_HAVE_AVX2_BATCH)
bool cpu_has_avx2() {
  // x86-64-v3 as GCC compiles for it: AVX2, FMA, BMI1/2, F16C, LZCNT (abm), MOVBE.
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi") &&
         __builtin_cpu_supports("bmi2") && __builtin_cpu_supports("f16c") && __builtin_cpu_supports("abm") &&
         __builtin_cpu_supports("movbe");
}
#endif
bool cpu_runs_anything() { return true; }

// The builds this binary has, widest first: the order bond_batch() prefers them in.
struct Build {
  const char* name;
  BatchFn fn;
  ContactBatchFn contact_fn;
  bool (*cpu_runs)();
};
constexpr Build kBuilds[] = {
#if defined(RUBBLE_HAVE_AVX512_BATCH)
    {"avx512", &bond_batch_avx512, &contact_batch_avx512, &cpu_has_avx512},
#endif
#if defined(RUBBLE_HAVE_AVX2_BATCH)
    {"avx2", &bond_batch_avx2, &contact_batch_avx2, &cpu_has_avx2},
#endif
    {"baseline", &bond_batch_base, &contact_batch_base, &cpu_runs_anything},
};

const Build* find(const char* isa) {
  for (const Build& b : kBuilds)
    if (!std::strcmp(isa, b.name)) return b.cpu_runs() ? &b : nullptr;
  return nullptr;
}

// The widest build this CPU runs, unless RUBBLE_BATCH_ISA names another one it can run (for
// benchmarks and tests); a name it cannot run is reported once and ignored.
const Build& choose() {
  const char* want = std::getenv("RUBBLE_BATCH_ISA");
  if (want && *want) {
    if (const Build* b = find(want)) return *b;
    std::fprintf(stderr, "rubble: RUBBLE_BATCH_ISA=%s is not a build this binary and CPU run "
                 "(baseline, avx2, avx512); using the default\n", want);
  }
  for (const Build& b : kBuilds)
    if (b.cpu_runs()) return b;
  return kBuilds[sizeof kBuilds / sizeof kBuilds[0] - 1];  // not reached: the baseline runs anywhere
}
const Build& chosen() {
  static const Build& b = choose();
  return b;
}
}  // namespace

BatchFn bond_batch_build(const char* isa) {
  const Build* b = find(isa);
  return b ? b->fn : nullptr;
}

int bond_batch(const BatchIn& in, bool uniform, bool damping) { return chosen().fn(in, uniform, damping); }

void contact_batch(const ContactBatchIn& in) { chosen().contact_fn(in); }

ContactBatchFn contact_batch_build(const char* isa) {
  const Build* b = find(isa);
  return b ? b->contact_fn : nullptr;
}

const char* bond_batch_isa() { return chosen().name; }

#if defined(__x86_64__) || defined(__i386__)
namespace {
// Intel family 6 model number (CPUID leaf 1), 0 elsewhere.
unsigned intel_model() {
  if (!__builtin_cpu_is("intel")) return 0;
  unsigned a, b, c, d;
  __asm__ volatile("cpuid" : "=a"(a), "=b"(b), "=c"(c), "=d"(d) : "a"(1), "c"(0));
  const unsigned family = (a >> 8) & 0xf, model = ((a >> 4) & 0xf) | (((a >> 16) & 0xf) << 4);
  return family == 6 ? model : 0;
}
}  // namespace
#endif

bool bond_batch_hw_gather() {
  // Measured on the 1-layer bench sheet (docs/benchmarks/bond_cost.md, docs/native.md): on AMD
  // Zen 5 the batch takes 15 % less time with plain loads than with 512-bit gathers; on Intel
  // Emerald Rapids (model 207) the gathers win; on an Intel Skylake-SP/Cascade Lake (model 85) the
  // plain loads win by 15-30 % (2026-12-19; a likely reason, not checked: Intel's Gather Data
  // Sampling microcode fix slows gathers on its cores before Sapphire Rapids, model 143). So:
  // gathers on Intel from model 143 on.
  static const bool hw = [] {
    const char* e = std::getenv("RUBBLE_BATCH_GATHER");
    if (e && !std::strcmp(e, "hw")) return true;
    if (e && !std::strcmp(e, "loads")) return false;
#if defined(__x86_64__) || defined(__i386__)
    return intel_model() >= 143;
#else
    return false;
#endif
  }();
  return hw;
}

}  // namespace rubble
