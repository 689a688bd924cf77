#pragma once
// The variant registry every kernel family shares. A family declares its variants in
// one table per ISA translation unit (the ISA's flags compile it); the family's .cpp
// joins the tables once into variants(), which tests (TEST_P) and benchmarks expand,
// and variant_for(isa) resolves the one a compiled model calls. A variant struct has
// at least `name`, `isa` and optionally `is_default` (several variants of one ISA: the
// one the graph uses).
#include <initializer_list>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "kernels/common/cpu.h"

namespace imutext::registry {

// Joins the per-ISA tables once (first call); the storage lives for the process.
template <class V>
std::span<const V> join(std::initializer_list<std::span<const V>> parts) {
  static const std::vector<V> all = [&] {
    std::vector<V> v;
    for (std::span<const V> p : parts) v.insert(v.end(), p.begin(), p.end());
    return v;
  }();
  return all;
}

// The variant of `isa` the graph runs: the one marked is_default, else the first of
// that ISA. Throws std::invalid_argument naming the family when it has none (a
// compiled model asks for one ISA for every family; there is no silent fallback).
template <class V>
const V& variant_for(std::span<const V> all, Isa isa, std::string_view family) {
  const V* first = nullptr;
  for (const V& v : all) {
    if (v.isa != isa) continue;
    if constexpr (requires { v.is_default; }) {
      if (v.is_default) return v;
    }
    if (!first) first = &v;
  }
  if (first) return *first;
  throw std::invalid_argument("imutext: kernel family '" + std::string(family) + "' has no " +
                              std::string(isa_name(isa)) + " variant");
}

}  // namespace imutext::registry
