#pragma once
// Runtime CPU dispatch. Every SIMD kernel family has variants per instruction set, each
// in its own translation unit compiled with that set's flags (*_avx512.cpp,
// *_avx2.cpp), listed in <family>_variants() (kernels/common/registry.h). A compiled
// model chooses one Isa (best_isa() by default) and resolves <family>_variant(isa) once
// per op; isa_supported() says whether a variant may run on this machine.
#include <cstdint>
#include <string_view>

namespace imutext {

enum class Isa : uint8_t {
  kScalar,  // portable C++, always available: the reference path for every family
  kAvx2,    // AVX2 + FMA (x86-64-v3, the build's baseline)
  kAvx512,  // AVX-512 F/BW/DQ/VL
};
using GemmIsa = Isa;

// True when this machine can run code compiled for `isa`.
bool isa_supported(Isa isa);

// AVX512-BF16 (vdpbf16ps, vcvtne2ps2bf16) on top of kAvx512: not an Isa of its own,
// because only the bf16 GEMM uses it; its variants are kAvx512 variants that also
// need this (GemmVariant::needs_avx512_bf16).
bool has_avx512_bf16();

// The widest supported ISA, unless the environment variable IMUTEXT_ISA
// (scalar | avx2 | avx512) asks for another one (for tests and comparisons). Asking
// for an ISA the machine lacks, or an unknown name, falls back to the widest one
// with a warning on stderr. Computed once, then cached.
Isa best_isa();

std::string_view isa_name(Isa isa);  // "scalar", "avx2", "avx512"

}  // namespace imutext
