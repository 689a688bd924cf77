#pragma once
// How a planned op's work is shared by an OpenMP team (model/graph/plan.cpp): each
// thread takes its static share; barriers come from the plan.
#include <algorithm>
#include <cstddef>

namespace imutext::team {

constexpr float kLnEps = 1e-5f;
constexpr size_t kAlign = 16;  // floats: 64 bytes

inline size_t round_up(size_t n) { return (n + kAlign - 1) / kAlign * kAlign; }

// Thread tid's contiguous share of n items.
struct Range {
  int b, e;
  bool empty() const { return b >= e; }
};
inline Range share(int n, int tid, int nt) {
  const int q = n / nt, r = n % nt;
  const int b = tid * q + std::min(tid, r);
  return {b, b + q + (tid < r ? 1 : 0)};
}

}  // namespace imutext::team
