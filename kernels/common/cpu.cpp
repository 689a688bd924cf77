#include "kernels/common/cpu.h"

#include <cstdio>
#include <cstdlib>

namespace imutext {

bool isa_supported(Isa isa) {
  __builtin_cpu_init();  // needed when called from static initialisers
  switch (isa) {
    case Isa::kScalar: return true;
    case Isa::kAvx2: return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    case Isa::kAvx512:
      return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
             __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
  }
  return false;
}

bool has_avx512_bf16() {
  __builtin_cpu_init();
  return isa_supported(Isa::kAvx512) && __builtin_cpu_supports("avx512bf16");
}

std::string_view isa_name(Isa isa) {
  switch (isa) {
    case Isa::kScalar: return "scalar";
    case Isa::kAvx2: return "avx2";
    case Isa::kAvx512: return "avx512";
  }
  return "?";
}

namespace {

Isa widest() {
  if (isa_supported(Isa::kAvx512)) return Isa::kAvx512;
  if (isa_supported(Isa::kAvx2)) return Isa::kAvx2;
  return Isa::kScalar;
}

Isa choose() {
  const Isa w = widest();
  const char* env = std::getenv("IMUTEXT_ISA");
  if (!env || !*env) return w;
  const std::string_view s = env;
  for (Isa i : {Isa::kScalar, Isa::kAvx2, Isa::kAvx512}) {
    if (s != isa_name(i)) continue;
    if (isa_supported(i)) return i;
    std::fprintf(stderr, "imutext: IMUTEXT_ISA=%s is not supported here, using %s\n", env, isa_name(w).data());
    return w;
  }
  std::fprintf(stderr, "imutext: unknown IMUTEXT_ISA=%s (scalar|avx2|avx512), using %s\n", env, isa_name(w).data());
  return w;
}

}  // namespace

Isa best_isa() {
  static const Isa isa = choose();
  return isa;
}

}  // namespace imutext
