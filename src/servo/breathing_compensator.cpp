#include <pivot/servo/breathing_compensator.hpp>

#include <Eigen/Cholesky>

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace pivot::servo {

BreathingCompensator::BreathingCompensator(const BreathingCompensationParams& params) : params_(params) {
  if (params.harmonics < 1 || params.harmonics > 3 || !(params.memory_s > 0) || !(params.min_fit_periods >= 0) ||
      !std::isfinite(params.min_fit_periods) || !(params.max_correction > 0) || !std::isfinite(params.memory_s) ||
      !std::isfinite(params.max_correction) || !(params.settle_periods >= 0) || !std::isfinite(params.settle_periods) ||
      !(params.gate_fraction > 0 && params.gate_fraction <= 1) || !(params.gate_timeout_periods >= 0) ||
      !std::isfinite(params.gate_timeout_periods) || !(params.mpd_final_px > 0) || !std::isfinite(params.mpd_final_px) ||
      !(params.gate_integral_gain >= 0 && params.gate_integral_gain <= 1) || !(params.robust_scale >= 0) ||
      !std::isfinite(params.robust_scale) || !(params.approach_decay_periods >= 0) ||
      !std::isfinite(params.approach_decay_periods)) {
    throw std::invalid_argument(
        "invalid breathing compensation parameters: harmonics 1…3, memory_s > 0, min_fit_periods ≥ 0, "
        "settle_periods ≥ 0, gate_fraction in (0, 1], gate_timeout_periods ≥ 0, max_correction > 0, mpd_final_px > 0, gate_integral_gain in [0, 1], "
        "robust_scale ≥ 0, approach_decay_periods ≥ 0");
  }
  n_ = 2 + 2 * params.harmonics + (params.approach_decay_periods > 0 ? 1 : 0);
  A_.setZero(n_, n_);
  B_.setZero(n_, 6);
  theta_.setZero(n_, 6);
}

void BreathingCompensator::reset() {
  A_.setZero();
  B_.setZero();
  theta_.setZero();
  samples_ = 0;
  ready_ = false;
}

void BreathingCompensator::regressorAt(double tau, double phase_rad, Regressor& out) const {
  out.resize(n_);
  out(0) = 1.0;
  out(1) = tau;
  for (int k = 1; k <= params_.harmonics; ++k) {
    out(2 * k) = std::cos(k * phase_rad);
    out(2 * k + 1) = std::sin(k * phase_rad);
  }
  if (params_.approach_decay_periods > 0) out(2 + 2 * params_.harmonics) = std::exp(-tau / params_.approach_decay_periods);
}

void BreathingCompensator::add(double time_s, double phase_rad, double period_s, const Vector6d& e) {
  if (!std::isfinite(time_s) || !std::isfinite(phase_rad) || !(period_s > 0) || !std::isfinite(period_s) ||
      !e.allFinite() || (samples_ > 0 && time_s <= last_t_)) {
    return;
  }
  if (samples_ == 0) t0_ = time_s;
  const double forget = samples_ == 0 ? 1.0 : std::exp(-(time_s - last_t_) / params_.memory_s);
  last_t_ = time_s;
  Regressor x;
  regressorAt((time_s - t0_) / period_s, phase_rad, x);
  double w = 1.0;  // Cauchy weight (BreathingCompensationParams::robust_scale)
  if (params_.robust_scale > 0) {
    const double r = e.cwiseAbs().maxCoeff() / params_.robust_scale;
    w = 1.0 / (1.0 + r * r);
  }
  A_ = forget * A_ + w * x * x.transpose();
  B_ = forget * B_ + w * x * e.transpose();
  ++samples_;
  ready_ = false;
  if (time_s - t0_ >= params_.min_fit_periods * period_s && samples_ >= 2 * n_) solve();
}

void BreathingCompensator::solve() {
  // Scale-free conditioning test: the normal matrix's diagonal normalised to 1.
  Regressor d = A_.diagonal().cwiseSqrt();
  if ((d.array() <= 0).any()) return;
  Regressor d_inv = d.cwiseInverse();
  Normal An = d_inv.asDiagonal() * A_ * d_inv.asDiagonal();
  Eigen::LDLT<Normal> ldlt(An);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-6)) return;
  Coefficients scaled = ldlt.solve(d_inv.asDiagonal() * B_);
  theta_ = d_inv.asDiagonal() * scaled;
  ready_ = theta_.allFinite();
  if (!ready_) theta_.setZero();
}

BreathingCompensator::Vector6d BreathingCompensator::unclamped(double phase_rad, double phase_ref_rad) const {
  Vector6d c = Vector6d::Zero();
  for (int k = 1; k <= params_.harmonics; ++k) {
    const double dc = std::cos(k * phase_rad) - std::cos(k * phase_ref_rad);
    const double ds = std::sin(k * phase_rad) - std::sin(k * phase_ref_rad);
    c += dc * theta_.row(2 * k).transpose() + ds * theta_.row(2 * k + 1).transpose();
  }
  return c;
}

BreathingCompensator::Vector6d BreathingCompensator::periodic(double phase_rad, double phase_ref_rad) const {
  if (!ready_) return Vector6d::Zero();
  return unclamped(phase_rad, phase_ref_rad).cwiseMax(-params_.max_correction).cwiseMin(params_.max_correction);
}

bool BreathingCompensator::inGate(double phase_rad, double phase_ref_rad) const {
  if (!ready_) return false;
  constexpr int kGrid = 64;
  double peak = 0.0;
  for (int i = 0; i < kGrid; ++i) {
    const double phi = 2.0 * std::numbers::pi * i / kGrid;
    peak = std::max(peak, unclamped(phi, phase_ref_rad).cwiseAbs().maxCoeff());
  }
  constexpr double kNoBreathing = 1e-4;  // task-error units: 5 µm at 5 cm
  if (peak < kNoBreathing) return true;
  return unclamped(phase_rad, phase_ref_rad).cwiseAbs().maxCoeff() <= params_.gate_fraction * peak;
}

}  // namespace pivot::servo
