// Respiratory compensation (docs/method.md §respiratory-compensation): the fit separates the breathing's
// periodic part from the camera's slow error, and the correction is zero at the view's capture phase.
#include <pivot/servo/breathing_compensator.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>

namespace pivot::servo {
namespace {

constexpr double kPi = std::numbers::pi;
using Vector6d = BreathingCompensator::Vector6d;

TEST(VentilatorPhase, WrapsIntoZeroToTwoPiOnBothSidesOfTheOnset) {
  EXPECT_NEAR(ventilatorPhase(10.0, 5.0, 10.0), 0.0, 1e-12);
  EXPECT_NEAR(ventilatorPhase(10.0, 5.0, 11.25), 0.5 * kPi, 1e-12);
  EXPECT_NEAR(ventilatorPhase(10.0, 5.0, 8.75), 1.5 * kPi, 1e-12);   // a frame older than the onset
  EXPECT_NEAR(ventilatorPhase(10.0, 5.0, 27.5), kPi, 1e-12);         // three cycles later
  for (double t = -20; t < 20; t += 0.37) {
    const double p = ventilatorPhase(0.3, 4.0, t);
    EXPECT_GE(p, 0.0);
    EXPECT_LT(p, 2 * kPi);
  }
}

// The task error of a servo converging slowly (exponential) while the organs breathe (two harmonics), plus
// noise; seed 5.
struct Synthetic {
  double period = 5.0;
  double phase0 = 0.7;
  Vector6d bias0 = (Vector6d() << 0.02, -0.01, 0.015, 0.004, -0.003, 0.001).finished();
  Vector6d a1 = (Vector6d() << 0.004, 0.003, 0.03, 0.008, 0.003, 0.0).finished();
  Vector6d b2 = (Vector6d() << 0.0, 0.001, 0.006, 0.001, 0.0, 0.0).finished();
  double phase(double t) const { return std::fmod(2 * kPi * t / period + phase0, 2 * kPi); }
  Vector6d breathing(double phi) const { return a1 * std::sin(phi) + b2 * std::cos(2 * phi); }
  Vector6d camera(double t) const { return bias0 * std::exp(-t / 8.0); }
};

TEST(BreathingCompensator, RemovesThePeriodicPartRelativeToTheCapturePhaseAndKeepsTheCamerasError) {
  const Synthetic w;
  BreathingCompensator c;
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.001);
  const double dt = 1.0 / 15.0;  // analysed frames
  const double phase_view = 2.1;
  double t = 0;
  for (; t < 0.9 * w.period; t += dt) {
    Vector6d e = w.camera(t) + w.breathing(w.phase(t)) - w.breathing(phase_view);
    for (int i = 0; i < 6; ++i) e(i) += noise(rng);
    c.add(t, w.phase(t), w.period, e);
  }
  EXPECT_FALSE(c.ready()) << "less than one period seen";
  EXPECT_TRUE(c.periodic(1.0, phase_view).isZero());
  double worst = 0, worst_raw = 0;
  for (; t < 4 * w.period; t += dt) {
    Vector6d e = w.camera(t) + w.breathing(w.phase(t)) - w.breathing(phase_view);
    for (int i = 0; i < 6; ++i) e(i) += noise(rng);
    c.add(t, w.phase(t), w.period, e);
    if (t < w.period) continue;  // the fit is applied from one period on
    ASSERT_TRUE(c.ready()) << "t = " << t;
    const Vector6d corrected = e - c.periodic(w.phase(t), phase_view);
    worst = std::max(worst, (corrected - w.camera(t)).cwiseAbs().maxCoeff());
    worst_raw = std::max(worst_raw, (e - w.camera(t)).cwiseAbs().maxCoeff());
  }
  EXPECT_GT(worst_raw, 0.03);  // the breathing dominates the raw error (e_vz ±0.03)
  EXPECT_LT(worst, 0.006) << "the corrected error follows the camera's own error";
  EXPECT_TRUE(c.periodic(phase_view, phase_view).isZero(1e-15)) << "no correction at the capture phase";
}

// The approach to the view: a camera error that starts at five times the breathing's and decays within a
// breath (time constant 1.5 s = 0.3 periods), which bias and drift do not describe, on top of the synthetic
// world; noise seed 11. Returns the worst deviation of the corrected error from the camera's own error from
// 1.5 periods on (the approach is then below 1 % of its start, its frames still in the fit's memory) over a
// goal of @p periods periods; every frame from then on must find the fit ready.
double worstDeviationAfterAnApproach(const BreathingCompensationParams& p, double approach_scale, double periods = 3) {
  const Synthetic w;
  const Vector6d approach = (Vector6d() << 0.15, -0.1, 0.12, 0.05, 0.06, -0.04).finished();
  auto camera = [&](double t) -> Vector6d { return approach_scale * approach * std::exp(-t / 1.5) + w.camera(t); };
  BreathingCompensator c(p);
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.001);
  const double phase_view = 2.1;
  double worst = 0;
  for (double t = 0; t < periods * w.period; t += 1.0 / 15.0) {
    Vector6d e = camera(t) + w.breathing(w.phase(t)) - w.breathing(phase_view);
    for (int i = 0; i < 6; ++i) e(i) += noise(rng);
    c.add(t, w.phase(t), w.period, e);
    if (t < 1.5 * w.period) continue;
    EXPECT_TRUE(c.ready()) << "t = " << t;
    const Vector6d corrected = e - c.periodic(w.phase(t), phase_view);
    worst = std::max(worst, (corrected - camera(t)).cwiseAbs().maxCoeff());
  }
  return worst;
}

BreathingCompensationParams fitWith(double robust_scale, double approach_decay_periods, int harmonics = 2) {
  BreathingCompensationParams p;
  p.robust_scale = robust_scale;
  p.approach_decay_periods = approach_decay_periods;
  p.harmonics = harmonics;
  return p;
}

// Unweighted, the approach dominates the fit's memory and leaks into the harmonics; with the Cauchy weights
// (BreathingCompensationParams::robust_scale) the harmonics stay the breathing's (docs/method.md
// §respiratory-compensation). The approach regressor is off here: the weights alone.
TEST(BreathingCompensator, RobustWeightsKeepTheApproachOutOfTheHarmonics) {
  const double plain = worstDeviationAfterAnApproach(fitWith(0.0, 0.0), 1.0);
  const double robust = worstDeviationAfterAnApproach(fitWith(0.03, 0.0), 1.0);
  // The weights also weigh the breathing's own peaks (e_vz ±0.03) less, which could bias its fit: checked without an approach.
  const double plain_no_approach = worstDeviationAfterAnApproach(fitWith(0.0, 0.0), 0.0);
  const double robust_no_approach = worstDeviationAfterAnApproach(fitWith(0.03, 0.0), 0.0);
  std::printf("worst deviation of the corrected error from the camera's: with the approach plain %.4f, robust %.4f; "
              "without it plain %.4f, robust %.4f\n", plain, robust, plain_no_approach, robust_no_approach);
  EXPECT_GT(plain, 0.01) << "the approach leaks into the unweighted fit's harmonics";
  EXPECT_LT(robust, 0.6 * plain);
  EXPECT_LT(robust_no_approach, 0.006) << "without an approach the weighted fit still removes the breathing";
}

// The same approach, described by the approach regressor (BreathingCompensationParams::approach_decay_periods)
// instead of being weighed down: the fit then has a shape for it and the harmonics keep the breathing's. The
// regressor is run at the approach's own 0.3 periods, at twice it (the default's 0.6: a real approach's shape is
// not exactly this one) and with three harmonics (the most regressors there can be). A long goal (40 periods)
// checks that the fit stays conditioned once the term has decayed to nothing.
TEST(BreathingCompensator, ApproachRegressorKeepsTheApproachOutOfTheHarmonics) {
  const double plain = worstDeviationAfterAnApproach(fitWith(0.0, 0.0), 1.0);
  const double matched = worstDeviationAfterAnApproach(fitWith(0.0, 0.3), 1.0);
  const double mismatched = worstDeviationAfterAnApproach(fitWith(0.0, 0.6), 1.0);
  const double three_harmonics = worstDeviationAfterAnApproach(fitWith(0.0, 0.6, 3), 1.0);
  const double no_approach = worstDeviationAfterAnApproach(fitWith(0.0, 0.6), 0.0);
  const double long_goal = worstDeviationAfterAnApproach(fitWith(0.0, 0.6), 1.0, 40);
  std::printf("worst deviation of the corrected error from the camera's: plain %.4f; approach term at 0.3 T %.4f, "
              "0.6 T %.4f, 0.6 T with 3 harmonics %.4f; no approach %.4f; 40 periods %.4f\n",
              plain, matched, mismatched, three_harmonics, no_approach, long_goal);
  EXPECT_GT(plain, 0.01) << "the approach leaks into the plain fit's harmonics";
  EXPECT_LT(matched, 0.006) << "a term of the approach's own shape takes it out of the harmonics";
  EXPECT_LT(mismatched, 0.6 * plain);
  EXPECT_LT(three_harmonics, 0.6 * plain);
  EXPECT_LT(no_approach, 0.006) << "without an approach the extra term costs the breathing's fit nothing";
  EXPECT_LT(long_goal, 0.6 * plain) << "the fit stays conditioned and right long after the term has decayed";
  EXPECT_EQ(BreathingCompensationParams{}.approach_decay_periods, 0.6) << "the default (docs/method.md)";
}

TEST(BreathingCompensator, ClampsTheCorrectionAndIgnoresBadOrOutOfOrderSamples) {
  BreathingCompensationParams p;
  p.max_correction = 0.01;
  BreathingCompensator c(p);
  const Synthetic w;
  double t = 0;
  for (; t < 2 * w.period; t += 0.1) c.add(t, w.phase(t), w.period, 10.0 * w.breathing(w.phase(t)));
  ASSERT_TRUE(c.ready());
  EXPECT_LE(c.periodic(0.5 * kPi, 1.5 * kPi).cwiseAbs().maxCoeff(), 0.01 + 1e-15);
  EXPECT_NEAR(c.periodic(0.5 * kPi, 1.5 * kPi)(2), 0.01, 1e-12);
  const int n = c.samples();
  Vector6d bad = Vector6d::Zero();
  bad(0) = std::nan("");
  c.add(t + 0.1, 0.3, w.period, bad);
  c.add(t - 5.0, 0.3, w.period, Vector6d::Zero());   // older than the last
  c.add(t + 0.2, 0.3, -1.0, Vector6d::Zero());       // no period
  EXPECT_EQ(c.samples(), n);
  c.reset();
  EXPECT_FALSE(c.ready());
  EXPECT_EQ(c.samples(), 0);
}

// Final convergence is judged only near the capture's phase, where the organs are where they were at the capture.
TEST(BreathingCompensator, GateOpensOnlyWhereTheFittedBreathingPartIsSmall) {
  const double period = 5.0, phase_view = 0.4;
  BreathingCompensator c;  // gate_fraction 0.2
  EXPECT_FALSE(c.inGate(phase_view, phase_view)) << "no fit yet";
  Vector6d shape = Vector6d::Zero();
  shape(2) = 0.03;  // e_vz: the organs along the optical axis
  for (double t = 0; t < 2 * period; t += 0.07) {
    const double phi = std::fmod(2 * kPi * t / period, 2 * kPi);
    c.add(t, phi, period, shape * (std::sin(phi) - std::sin(phase_view)));
  }
  ASSERT_TRUE(c.ready());
  EXPECT_TRUE(c.inGate(phase_view, phase_view));
  EXPECT_TRUE(c.inGate(phase_view + 0.05, phase_view));   // 0.03 · 0.046 against a peak of 0.03 · 1.39
  EXPECT_FALSE(c.inGate(phase_view + 0.5, phase_view));
  EXPECT_FALSE(c.inGate(0.5 * kPi + 0.2, phase_view));
  EXPECT_TRUE(c.inGate(kPi - phase_view, phase_view)) << "the other crossing of the same organ position";
  BreathingCompensationParams all;
  all.gate_fraction = 1.0;
  BreathingCompensator open(all);
  for (double t = 0; t < 2 * period; t += 0.07) {
    const double phi = std::fmod(2 * kPi * t / period, 2 * kPi);
    open.add(t, phi, period, shape * std::sin(phi));
  }
  EXPECT_TRUE(open.inGate(0.5 * kPi, phase_view));
  // No breathing in the error: every frame is in the gate.
  BreathingCompensator still;
  for (double t = 0; t < 2 * period; t += 0.07) still.add(t, std::fmod(2 * kPi * t / period, 2 * kPi), period, Vector6d::Zero());
  EXPECT_TRUE(still.inGate(0.5 * kPi, phase_view));
}

TEST(BreathingCompensator, RefusesInvalidParameters) {
  BreathingCompensationParams p;
  p.harmonics = 0;
  EXPECT_THROW(BreathingCompensator{p}, std::invalid_argument);
  p.harmonics = 4;
  EXPECT_THROW(BreathingCompensator{p}, std::invalid_argument);
  p = {};
  p.memory_s = 0;
  EXPECT_THROW(BreathingCompensator{p}, std::invalid_argument);
  p = {};
  p.gate_fraction = 0;
  EXPECT_THROW(BreathingCompensator{p}, std::invalid_argument);
  p = {};
  p.max_correction = std::nan("");
  EXPECT_THROW(BreathingCompensator{p}, std::invalid_argument);
  p = {};
  p.mpd_final_px = 0;
  EXPECT_THROW(BreathingCompensator{p}, std::invalid_argument);
  p.mpd_final_px = std::numeric_limits<double>::infinity();
  EXPECT_THROW(BreathingCompensator{p}, std::invalid_argument);
  p = {};
  p.robust_scale = -0.01;
  EXPECT_THROW(BreathingCompensator{p}, std::invalid_argument);
  p.robust_scale = std::nan("");
  EXPECT_THROW(BreathingCompensator{p}, std::invalid_argument);
  p = {};
  p.approach_decay_periods = -0.5;
  EXPECT_THROW(BreathingCompensator{p}, std::invalid_argument);
  p.approach_decay_periods = std::numeric_limits<double>::infinity();
  EXPECT_THROW(BreathingCompensator{p}, std::invalid_argument);
}

}  // namespace
}  // namespace pivot::servo
