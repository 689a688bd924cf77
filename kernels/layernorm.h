#pragma once
// LayerNorm over the last axis (nn.LayerNorm, biased variance, affine).
namespace imutext {

// y[r, :] = (x[r, :] − mean) / sqrt(var + eps) · gamma + beta for each of `rows`
// rows of width `dim`. Two-pass (mean, then centred variance) in double.
// x and y may alias.
void layernorm_ref(const float* x, int rows, int dim, int ldx, const float* gamma,
                   const float* beta, float eps, float* y, int ldy);

}  // namespace imutext
