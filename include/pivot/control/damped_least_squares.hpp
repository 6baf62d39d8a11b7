#pragma once
/// @file
/// Damped least squares from the SVD: J^# = V diag(σ_k / (σ_k² + μ²)) Uᵀ, the pseudo-inverse of eq. (pid)
/// (reference-implementation.md §1.6). Fixed-size matrices only, so nothing allocates.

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

}  // namespace pivot::control
