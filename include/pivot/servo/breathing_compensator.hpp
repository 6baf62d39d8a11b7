#pragma once
/// @file
/// Respiratory compensation of the task error from the ventilator's phase (beyond the paper,
/// docs/method.md §respiratory-compensation).
///
/// Near the target view the task error of a frame is, to first order, the sum of two parts: the camera's
/// pose error, which the servo must remove, and the organs' breathing, which is periodic in the ventilator's
/// phase φ and zero at the phase φ_v at which the view was captured (the organs were there then). The
/// compensator fits, per DOF, by exponentially forgotten least squares over the frames of the current goal,
///
///     e(t) ≈ b₀ + b₁ (t − t₀)/T [+ b₂ exp(−(t − t₀)/(a T))] + Σ_{k=1..K} a_k cos kφ(t) + c_k sin kφ(t),
///
/// (the bias, drift and optional approach term stand for the camera's own pose error, the harmonics for the
/// breathing), and
/// returns the periodic part relative to the view's phase, F(φ) − F(φ_v). The servo subtracts it: it then
/// steers on the camera's pose error alone and brings the camera to where the view was captured instead of
/// chasing the organs with the loop's lag.

#include <pivot/servo/ports.hpp>  // ventilatorPhase

#include <Eigen/Core>

namespace pivot::servo {

struct BreathingCompensationParams {
  /// Off: the paper's servo (every frame's error as it is).
  bool enabled = false;
  int harmonics = 2;              ///< K, Fourier harmonics of the ventilator phase (1…3)
  double memory_s = 10.0;         ///< time constant of the fit's exponential forgetting (s)
  /// Robust weights (task-error units; 0 = off, every frame weight 1): a frame's weight in the fit is
  /// 1 / (1 + (‖e‖∞ / robust_scale)²) (Cauchy). The approach to the view leaves errors several times the
  /// breathing's, which the bias and drift do not describe and which would otherwise dominate the fit's
  /// memory and leak into the harmonics (docs/method.md §respiratory-compensation).
  double robust_scale = 0.0;
  /// Approach regressor (ventilator periods; 0 = off): a term exp(−(t − t₀)/(a T)) beside the bias and drift, so
  /// the fit has a shape for the camera's approach to the view, whose error decays within a breath or two of
  /// the goal's start and would otherwise leak into the harmonics (docs/method.md §respiratory-compensation).
  /// It describes the camera's own error: the correction is still the harmonics alone. 0.6: within the closed
  /// loop's measured approach (`scripts/approach-decay`), chosen over 0.9 by realistic trials (docs/method.md).
  double approach_decay_periods = 0.6;
  /// The correction is applied once the fit has seen frames over this many ventilator periods.
  double min_fit_periods = 1.0;
  /// Final convergence is judged only once the correction has been applied for this many periods (the
  /// servo needs that long to bring the camera from where the plain servo left it; docs/method.md
  /// §respiratory-compensation).
  double settle_periods = 1.0;
  /// … and only on frames at which the fitted breathing part is small: ‖F(φ) − F(φ_v)‖∞ at most this
  /// fraction of its peak over the breath (near the capture's phase the image shows the camera's own error;
  /// elsewhere the organs' displacement can cancel a camera error and fake a match). 1 = every frame.
  double gate_fraction = 0.2;
  /// If the gate has not confirmed convergence this many periods after settling, every frame is judged
  /// again (the paper's criterion, the compensation still on): the view at the capture's phase may stay above
  /// the threshold when the camera cannot reach the capture's pose exactly (e.g. the RCM target a fraction of
  /// a millimetre off the port), and a servo that never ends helps no one. 0 = never.
  double gate_timeout_periods = 3.0;
  /// Bound on each component of the correction (task-error units): a fit gone wrong cannot steer far.
  /// The organs' 2 mm seen from 5 cm give ≈ 0.04 in e_v.
  double max_correction = 0.1;
  /// Integral action on the gate's frames, per breath: once settled, at the end of each passage through the
  /// gate this times the passage's mean corrected error is added to an offset that the servo's input carries
  /// from then on (each component bounded by max_correction). Near the capture's phase the corrected error is
  /// the camera's own (the correction is ≈ 0 there, whatever the fit's error), so the offset drives it to zero
  /// where the fit's error would otherwise shift the servo's equilibrium (docs/method.md
  /// §respiratory-compensation). 0 = off.
  double gate_integral_gain = 0.0;
  /// Final convergence threshold on the servo's MPD on the gate's frames (px; the stricter of this and
  /// SessionParams::mpd_final_px counts; after gate_timeout_periods the session's, the paper's). The paper's 1.5 px
  /// is where a servo that chases the breathing can stop; with the breathing removed and convergence judged at the
  /// capture's phase the view matches closer (docs/method.md §respiratory-compensation).
  double mpd_final_px = 1.0;
};

class BreathingCompensator {
 public:
  using Vector6d = Eigen::Matrix<double, 6, 1>;
  static constexpr int kMaxRegressors = 9;  ///< 2 + 2 × 3 harmonics + the approach term
  /// @throws std::invalid_argument for harmonics outside 1…3, memory_s ≤ 0, min_fit_periods < 0,
  ///         settle_periods < 0, gate_fraction outside (0, 1], gate_timeout_periods < 0, max_correction ≤ 0,
  ///         mpd_final_px ≤ 0, gate_integral_gain outside [0, 1], robust_scale < 0 or approach_decay_periods < 0
  ///         (checked also when disabled).
  explicit BreathingCompensator(const BreathingCompensationParams& params = {});

  /// Forgets everything (a new goal or vertex).
  void reset();
  /// Adds the task error @p e of a frame captured at @p time_s, ventilator phase @p phase_rad, period
  /// @p period_s. Frames must come in time order; an older or non-finite sample is ignored. Never allocates.
  void add(double time_s, double phase_rad, double period_s, const Vector6d& e);
  /// The fit covers min_fit_periods and is well conditioned.
  bool ready() const { return ready_; }
  /// F(φ) − F(φ_ref), each component clamped to ±max_correction; zero when not ready().
  Vector6d periodic(double phase_rad, double phase_ref_rad) const;
  /// ready() and ‖F(φ) − F(φ_ref)‖∞ ≤ gate_fraction × its peak over φ (or that peak is below 1e-4: no
  /// breathing to speak of).
  bool inGate(double phase_rad, double phase_ref_rad) const;
  int samples() const { return samples_; }

 private:
  using Regressor = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxRegressors, 1>;
  using Normal = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxRegressors, kMaxRegressors>;
  using Coefficients = Eigen::Matrix<double, Eigen::Dynamic, 6, 0, kMaxRegressors, 6>;
  void regressorAt(double tau, double phase_rad, Regressor& out) const;
  void solve();
  Vector6d unclamped(double phase_rad, double phase_ref_rad) const;

  BreathingCompensationParams params_;
  int n_ = 0;  ///< regressors: 2 + 2K (+ 1 with the approach term, last)
  Normal A_;
  Coefficients B_;
  Coefficients theta_;
  double t0_ = 0.0, last_t_ = 0.0;
  int samples_ = 0;
  bool ready_ = false;
};

}  // namespace pivot::servo
