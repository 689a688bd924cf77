#pragma once
// Every LayerNorm of the base model (SPEC §2) as rows × dim: the one list
// tests/test_layernorm.cpp checks and bench/bench_layernorm.cpp times (until the
// graph's plan provides the shapes).
namespace imutext {

struct LayerNormShape {
  int rows, dim;
  const char* what;
};

inline constexpr LayerNormShape kBaseLayerNormShapes[] = {{480, 16, "sensor"}, {80, 96, "htt0"}, {40, 192, "htt1"},
                                                          {20, 384, "htt2"},   {8, 512, "text"}, {77, 768, "clip768"}};

}  // namespace imutext
