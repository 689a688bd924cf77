#pragma once
// Element-wise activations, scalar references (PyTorch semantics).
namespace imutext {

// Exact GELU, x·Φ(x) = 0.5·x·(1 + erf(x/√2)), as nn.GELU() (approximate='none').
float gelu_ref(float x);
// F.softplus with beta 1, threshold 20: x when x > 20, else log1p(exp(x)).
float softplus_ref(float x);
// CLIP's QuickGELU: x·sigmoid(1.702·x).
float quick_gelu_ref(float x);

void gelu_ref(float* x, int n);
void quick_gelu_ref(float* x, int n);

}  // namespace imutext
