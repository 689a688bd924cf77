#pragma once
// What every kernel family's test file shares: a TEST_P fixture over the family's
// variant list (<family>_variants(), all of it: a variant of an ISA this machine lacks
// is skipped, not dropped, so the list and the tests cannot drift apart), gtest's
// test-name generator giving the variant's name ("f32-gemm-12x32-avx512" →
// f32_gemm_12x32_avx512), and PrintTo so failures name the variant.
//
//   class LayerNorm : public VariantTest<LayerNormVariant> {};
//   TEST_P(LayerNorm, BaseShapes) { const LayerNormVariant& v = GetParam(); … }
//   INSTANTIATE_VARIANTS(LayerNorm, layernorm_variants());
#include <concepts>
#include <ostream>
#include <string>
#include <string_view>

#include <gtest/gtest.h>

#include "kernels/common/cpu.h"

namespace imutext {

template <class V>
concept KernelVariant = requires(const V& v) {
  { v.name } -> std::convertible_to<std::string_view>;
  { v.isa } -> std::convertible_to<Isa>;
};

// Found by ADL for every variant struct (they live in namespace imutext).
template <KernelVariant V>
void PrintTo(const V& v, std::ostream* os) {
  *os << v.name;
}

template <KernelVariant V>
class VariantTest : public ::testing::TestWithParam<V> {
 protected:
  void SetUp() override {
    const V& v = this->GetParam();
    if (!isa_supported(v.isa)) GTEST_SKIP() << v.name << ": this machine has no " << isa_name(v.isa);
    if constexpr (requires { v.supported(); })  // a variant may need more than its Isa (AVX512-BF16)
      if (!v.supported()) GTEST_SKIP() << v.name << ": this machine lacks an extension it needs";
  }
};

// A gtest name from a variant name: characters other than [A-Za-z0-9] become '_'.
inline std::string variant_test_name(std::string_view name) {
  std::string s(name);
  for (char& c : s)
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9'))) c = '_';
  return s;
}

}  // namespace imutext

// Instantiates the fixture over the whole list, one test per variant, named by it.
#define INSTANTIATE_VARIANTS(Fixture, list)                         \
  INSTANTIATE_TEST_SUITE_P(All, Fixture, ::testing::ValuesIn(list), \
                           [](const auto& info) { return ::imutext::variant_test_name(info.param.name); })
