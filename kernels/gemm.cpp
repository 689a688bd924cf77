#include "kernels/gemm.h"

#include "kernels/activation.h"

namespace imutext {

void gemm_ref(const GemmArgs& a) {
  for (int m = 0; m < a.M; ++m) {
    const float* xr = a.x + static_cast<int64_t>(m) * a.ldx;
    float* yr = a.y + static_cast<int64_t>(m) * a.ldy;
    for (int n = 0; n < a.N; ++n) {
      const float* wr = a.w + static_cast<int64_t>(n) * a.K;
      double acc = a.bias ? a.bias[n] : 0.0;
      for (int k = 0; k < a.K; ++k) acc += static_cast<double>(xr[k]) * wr[k];
      const float v = static_cast<float>(acc);
      switch (a.epilogue) {
        case Epilogue::kBias: yr[n] = v; break;
        case Epilogue::kBiasGelu: yr[n] = gelu_ref(v); break;
        case Epilogue::kBiasResidual: yr[n] += v; break;
      }
    }
  }
}

}  // namespace imutext
