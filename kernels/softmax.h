#pragma once
// Softmax over a row, in place. Entries equal to −inf are excluded (weight exactly 0);
// a row with every entry excluded becomes all zeros rather than NaN.
namespace imutext {

void softmax_ref(float* x, int n);

}  // namespace imutext
