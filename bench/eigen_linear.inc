// Body shared by the two Eigen translation units (included with EIGEN_LINEAR_NAME set).
#include <Eigen/Core>

namespace imutext::bench {
void EIGEN_LINEAR_NAME(const float* x, const float* w, const float* b, float* y, int M, int N, int K) {
  using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::Map<const RowMat> X(x, M, K), W(w, N, K);
  const Eigen::Map<const Eigen::RowVectorXf> B(b, N);
  Eigen::Map<RowMat> Y(y, M, N);
  Y.noalias() = X * W.transpose();
  Y.rowwise() += B;
}
}  // namespace imutext::bench
