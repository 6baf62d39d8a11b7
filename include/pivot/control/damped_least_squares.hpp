#pragma once
/// @file
/// Damped least squares, the pseudo-inverse of eq. (pid): J^# = V diag(σ_k / (σ_k² + μ²)) Uᵀ = Jᵀ (J Jᵀ + μ² I)⁻¹
/// (the authors computed it from a full SVD; docs/method.md §pid). Two forms of the same solution: from an SVD
/// (any μ ≥ 0, skips exactly-zero singular values) and from a Cholesky factorisation of the small R × R matrix
/// J Jᵀ + μ² I (μ > 0, or a full-row-rank J) — several times cheaper for the controller's 7 × (n + 1) J_cp.
/// Fixed-size or fixed-maximum-size matrices only, so nothing allocates.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/SVD>

namespace pivot::control {

/// x = J^# b with the damped pseudo-inverse of the matrix decomposed in @p svd (computed with at least thin
/// U and V). With μ = 0 this is the minimum-norm least-squares solution (singular values exactly 0 are skipped).
/// @param[in] svd  JacobiSVD of J (Rows × Cols)
/// @param[in] mu   damping μ ≥ 0 (same units as the singular values)
template <class Svd, class VecB, class VecX>
void dampedLeastSquaresSolve(const Svd& svd, double mu, const Eigen::MatrixBase<VecB>& b,
                             Eigen::MatrixBase<VecX>& x) {
  const auto& sigma = svd.singularValues();
  const double mu2 = mu * mu;
  x.setZero();
  for (Eigen::Index k = 0; k < sigma.size(); ++k) {
    const double s = sigma[k];
    const double denominator = s * s + mu2;
    if (denominator <= 0.0) continue;
    const double coefficient = s / denominator * svd.matrixU().col(k).dot(b);
    x += coefficient * svd.matrixV().col(k);
  }
}

/// x = Jᵀ (J Jᵀ + μ² I)⁻¹ b: the damped least-squares solution of dampedLeastSquaresSolve (equal for μ > 0, and
/// for μ = 0 when J has full row rank) from the Cholesky factorisation of the Rows × Rows matrix J Jᵀ + μ² I.
/// @param[in]  J    Rows × N (N ≥ 1, any N, fixed maximum size)
/// @param[in]  mu   damping μ ≥ 0
/// @param[out] x    N
/// @param      llt  workspace
/// @return false, with @p x unchanged, when J Jᵀ + μ² I is not numerically positive definite (μ = 0 and J
///         rank-deficient): use the SVD form then.
template <int Rows, class MatJ, class VecB, class VecX>
bool dampedLeastSquaresSolveCholesky(const Eigen::MatrixBase<MatJ>& J, double mu, const Eigen::MatrixBase<VecB>& b,
                                     Eigen::MatrixBase<VecX>& x, Eigen::LLT<Eigen::Matrix<double, Rows, Rows>>& llt) {
  Eigen::Matrix<double, Rows, Rows> A;
  A.noalias() = J.lazyProduct(J.transpose());
  A.diagonal().array() += mu * mu;
  llt.compute(A);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Matrix<double, Rows, 1> y = llt.solve(b);
  if (!y.allFinite()) return false;
  x.noalias() = J.transpose().lazyProduct(y);
  return true;
}

}  // namespace pivot::control
