#pragma once
// One finite-difference harness for every analytic Jacobian in pivot (manif-style): central
// differences of the function, compared entry-wise with the analytic Jacobian over many samples.
//
// Usage:
//   auto samples = pivot::test::uniformSamples(lower, upper, 1000, /*seed=*/42);
//   EXPECT_TRUE(pivot::test::checkJacobian(samples, f, J, 1e-6));          // f: R^n -> R^m
//   EXPECT_TRUE(pivot::test::checkPoseJacobian(samples, pose, J, 1e-6));   // pose: R^n -> SE(3), rows [v; ω]
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <random>
#include <sstream>
#include <vector>

namespace pivot::test {

/// @p count points drawn uniformly from the box [lower, upper] with std::mt19937_64(@p seed).
inline std::vector<Eigen::VectorXd> uniformSamples(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                                                   int count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<Eigen::VectorXd> samples;
  samples.reserve(static_cast<std::size_t>(count));
  for (int k = 0; k < count; ++k) {
    Eigen::VectorXd x(lower.size());
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      x[i] = std::uniform_real_distribution<double>(lower[i], upper[i])(rng);
    }
    samples.push_back(x);
  }
  return samples;
}

/// Central-difference Jacobian of f: R^n -> R^m at x.
template <class F>
Eigen::MatrixXd numericJacobian(F&& f, const Eigen::VectorXd& x, double h = 1e-6) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd J(f0.size(), x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    J.col(i) = (f(xp) - f(xm)) / (2.0 * h);
  }
  return J;
}

/// Central-difference geometric Jacobian of pose: R^n -> SE(3) at x, world frame, rows [v; ω]:
/// v = dp/dx_i, ω = log(R(x + h e_i) R(x − h e_i)ᵀ) / 2h.
template <class F>
Eigen::Matrix<double, 6, Eigen::Dynamic> numericPoseJacobian(F&& pose, const Eigen::VectorXd& x, double h = 1e-6) {
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    const Eigen::Isometry3d Tp = pose(xp), Tm = pose(xm);
    const Eigen::AngleAxisd dR(Tp.linear() * Tm.linear().transpose());
    J.col(i).head<3>() = (Tp.translation() - Tm.translation()) / (2.0 * h);
    J.col(i).tail<3>() = dR.angle() * dR.axis() / (2.0 * h);
  }
  return J;
}

namespace detail {
template <class Numeric, class Analytic>
::testing::AssertionResult compareOverSamples(const std::vector<Eigen::VectorXd>& samples, Numeric&& numeric,
                                              Analytic&& analytic, double tolerance) {
  double worst = 0.0;
  std::size_t worst_index = 0;
  Eigen::MatrixXd worst_numeric, worst_analytic;
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const Eigen::MatrixXd Jn = numeric(samples[k]);
    const Eigen::MatrixXd Ja = analytic(samples[k]);
    if (Jn.rows() != Ja.rows() || Jn.cols() != Ja.cols()) {
      return ::testing::AssertionFailure() << "sample " << k << ": analytic Jacobian is " << Ja.rows() << "x"
                                           << Ja.cols() << ", numeric " << Jn.rows() << "x" << Jn.cols();
    }
    const double err = (Jn - Ja).cwiseAbs().maxCoeff();
    if (!std::isfinite(err) || err > worst) {
      worst = std::isfinite(err) ? err : INFINITY;
      worst_index = k;
      worst_numeric = Jn;
      worst_analytic = Ja;
    }
  }
  if (worst <= tolerance) {
    return ::testing::AssertionSuccess() << "max |J_analytic - J_numeric| = " << worst << " over "
                                         << samples.size() << " samples";
  }
  std::ostringstream msg;
  msg << "max |J_analytic - J_numeric| = " << worst << " > " << tolerance << " at sample " << worst_index
      << "\nx = " << samples[worst_index].transpose() << "\nanalytic:\n"
      << worst_analytic << "\nnumeric:\n"
      << worst_numeric;
  return ::testing::AssertionFailure() << msg.str();
}
}  // namespace detail

/// Checks J(x) against central differences of f over all samples; passes when every entry of every
/// sample agrees within @p tolerance.
template <class F, class JF>
::testing::AssertionResult checkJacobian(const std::vector<Eigen::VectorXd>& samples, F&& f, JF&& jacobian,
                                         double tolerance, double h = 1e-6) {
  return detail::compareOverSamples(
      samples, [&](const Eigen::VectorXd& x) { return numericJacobian(f, x, h); },
      [&](const Eigen::VectorXd& x) { return Eigen::MatrixXd(jacobian(x)); }, tolerance);
}

/// As checkJacobian for a pose-valued function; the analytic Jacobian has rows [v; ω] in the world frame.
template <class F, class JF>
::testing::AssertionResult checkPoseJacobian(const std::vector<Eigen::VectorXd>& samples, F&& pose, JF&& jacobian,
                                             double tolerance, double h = 1e-6) {
  return detail::compareOverSamples(
      samples, [&](const Eigen::VectorXd& x) { return Eigen::MatrixXd(numericPoseJacobian(pose, x, h)); },
      [&](const Eigen::VectorXd& x) { return Eigen::MatrixXd(jacobian(x)); }, tolerance);
}

}  // namespace pivot::test
