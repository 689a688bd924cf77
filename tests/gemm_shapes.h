#pragma once
// Every Linear of the base model (SPEC §3–§7) as M×K→N, with whether the model gives it
// a bias (the merge reductions have none). The one list tests/test_gemm.cpp checks and
// bench/bench_gemm.cpp times (until the graph's plan provides the shapes).
namespace imutext {

struct GemmShape {
  int M, K, N;
  bool bias;
  const char* what;
};

inline constexpr GemmShape kBaseGemmShapes[] = {
    {80, 72, 128, true, "sensor.unc.fc1"},  {80, 128, 72, true, "sensor.unc.fc2"},
    {480, 16, 48, true, "sensor.qkv"},      {480, 16, 16, true, "sensor.proj"},
    {480, 16, 64, true, "sensor.mlp.fc1"},  {480, 64, 16, true, "sensor.mlp.fc2"},
    {80, 96, 288, true, "htt0.qkv"},        {80, 96, 96, true, "htt0.proj"},
    {80, 96, 384, true, "htt0.fc1"},        {80, 384, 96, true, "htt0.fc2"},
    {40, 192, 576, true, "htt1.qkv"},       {40, 192, 192, true, "htt1.proj"},
    {40, 192, 768, true, "htt1.fc1"},       {40, 768, 192, true, "htt1.fc2"},
    {40, 192, 192, false, "htt0.merge"},    {20, 384, 1152, true, "htt2.qkv"},
    {20, 384, 1536, true, "htt2.fc1"},      {20, 1536, 384, true, "htt2.fc2"},
    {20, 384, 384, true, "htt2.proj/restore"}, {80, 96, 138, true, "head.fc2"},
    {1, 96, 96, true, "htt.cls"},           {8, 512, 1536, true, "text.qkv(8 labels)"},
    {8, 512, 2048, true, "text.fc1(8)"},    {8, 2048, 512, true, "text.fc2(8)"},
    {77, 512, 1536, true, "clip.in_proj"},  {77, 512, 2048, true, "clip.c_fc"},
    {77, 2048, 512, true, "clip.c_proj"},
};

}  // namespace imutext
