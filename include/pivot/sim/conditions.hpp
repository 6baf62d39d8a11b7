#pragma once
/// @file
/// The simulated world's conditions: the errors of real hardware and of a patient that the simulator adds
/// to its otherwise exact world (README §Conditions). The defaults in this header are the
/// `realistic` conditions; `models/conditions/ideal.yaml` switches every effect off (today's exact world),
/// `models/conditions/harsh.yaml` makes them larger. Every field can be overridden from YAML or from a
/// `section.field=value` string.
///
/// Usage:
///   pivot::sim::Options options;                               // realistic by default
///   options.conditions = pivot::sim::loadConditions("ideal");  // or "harsh", or a path to a YAML file
///   pivot::sim::applyConditionOverride(options.conditions, "arm.dead_time_s=0.02");

#include <pivot/servo/ports.hpp>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace pivot::sim {

/// Bad conditions file, unknown name or field, unparsable or out-of-range value.
class ConditionsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The arm as hardware behaves (KUKA LBR Med 7 on FRI position mode).
struct ArmConditions {
  // Kinematic calibration: the true arm differs from the URDF the controller uses (drawn once per seed).
  double joint_offset_sigma_rad = 3.4906585e-4;   ///< joint zero offsets, σ per joint (0.02°)
  double link_length_sigma_m = 0.0002;            ///< each joint origin's distance to its parent, σ
  double hand_eye_translation_sigma_m = 0.0005;   ///< the scope's mount on the flange, σ per axis
  double hand_eye_rotation_sigma_rad = 5.2359878e-3;  ///< its rotation, σ per axis (0.3°)
  // FRI position-mode response.
  double dead_time_s = 0.010;                     ///< command → start of motion (transport + interpolation)
  /// Joint position servo as a second-order system q̈ = ω²(q_ref − q) − 2ζω q̇ (ω = 2π f).
  /// 0: the first-order lag of Options::joint_time_constant_s instead (the exact world's arm).
  double servo_natural_frequency_hz = 15.0;
  double servo_damping_ratio = 0.9;
  /// A new joint state every this many seconds (FRI sample time); 0 = every physics step.
  double measurement_period_s = 0.005;
  double encoder_resolution_rad = 1e-5;           ///< quantisation step of measured positions (0 = none)
  double encoder_noise_sigma_rad = 5e-6;          ///< Gaussian noise of measured positions
  bool measure_external_torque = true;            ///< JointState::external_torque filled (τ_ext = Jᵀ F)
  double torque_noise_sigma_nm = 0.05;            ///< noise of the external torque estimate
  /// lbr_fri_ros2_stack's CommandGuard: a command outside the position limits, or a measured step beyond
  /// velocity limit × sample time, faults the arm (it stops and the connection drops: no valid state
  /// any more). false: such commands are refused or saturated and counted (the exact world's arm).
  bool command_guard = true;
};

/// The patient: ventilation and the abdominal wall.
struct PatientConditions {
  double breathing_rate_per_min = 12.0;           ///< ventilation rate
  double port_amplitude_m = 0.002;                ///< trocar port displacement amplitude (along world z)
  double organ_amplitude_m = 0.002;               ///< organ surface displacement amplitude (along world z)
  double breathing_phase_rad = 0.0;               ///< phase at t = 0
  /// Lateral stiffness of the abdominal wall at the port (N/m): the wall force is this × the distance
  /// of the shaft from the port. 0 = no wall model (force 0, no external torque).
  double wall_stiffness_n_per_m = 500.0;
  /// The ventilator's sync output (simulation::ventilatorSyncAt): σ of the timing error of each cycle's
  /// onset trigger (s). A trigger sampled at 100–200 Hz by the acquisition is a few ms off.
  double ventilator_sync_jitter_s = 0.005;
};

/// The endoscope image as a real camera head delivers it.
struct ImageConditions {
  /// Wet-tissue highlights of the tip light: strength of the specular lobe (1 = full scale at its peak at 5 cm;
  /// 0 = the exact world's matte tissue).
  double specular = 8.0;
  double specular_exponent = 100.0;               ///< Phong exponent of the lobe (higher = smaller spots)
  /// Exposure time over which the camera's motion blurs the frame (0 = no motion blur).
  double exposure_time_s = 0.016;
  double black_level = 16.0;                      ///< grey level of black (0..255)
  /// Auto exposure: gain that drives the mean grey level inside the FOV towards ae_target, adapting by
  /// ae_rate per frame, within [1/ae_max_gain, ae_max_gain]. ae_rate 0 = no auto exposure.
  double ae_target = 85.0;
  double ae_rate = 0.3;
  double ae_max_gain = 4.0;
  /// The field of view clipped by the sensor as on the real tilt scope: the circle's radius × this,
  /// its centre shifted right by this fraction of the frame (1 and 0 = the circle inside the frame).
  /// The defaults clip ~8 px of the circle at the right edge. (Circles clipped on two opposite sides,
  /// as in much clinical video, are beyond the vision layer's circle detector today: README §Conditions.)
  double fov_radius_scale = 1.1;
  double fov_centre_shift_x = 0.035;
  int jpeg_quality = 85;                          ///< JPEG compression quality 1..100 (0 = none)
  /// Tissue texture blur (Gaussian σ in texels) bringing the feature density to real tissue's
  /// (README §Conditions, tissue texture).
  double texture_blur_px = 1.6;
  std::string texture_path;                       ///< if set, this image is the tissue texture
  double haze = 0.0;                              ///< smoke/haze: fraction blended towards a grey veil
  /// How the simulator's renderer minifies the tissue texture, not an error of the camera: "trilinear" = MuJoCo's
  /// own filter (GL_LINEAR_MIPMAP_LINEAR, the default), "bilinear" = bilinear in the nearest mipmap level
  /// (GL_LINEAR_MIPMAP_NEAREST), which llvmpipe rasterises about a fifth faster. The servo's MPD between the two
  /// renders of one pose is ≈ 0.004 px (SimRender.TheTextureFilterIsInvisibleToTheServo), but over trials the
  /// bilinear one is not the same world: 38 of 50 realistic trials (seeds 11–20) converged with it against 50 of 50
  /// with the trilinear one, and the ideal world's reposition-cw seed 1 loses the view (README §Conditions).
  std::string texture_filter = "trilinear";
};

/// Whether ImageConditions::texture_filter renders trilinearly.
inline bool trilinearTextureFilter(const ImageConditions& image) { return image.texture_filter != "bilinear"; }

struct Conditions {
  std::string name = "realistic";
  /// Seeds every draw of the conditions (kinematic errors, encoder and torque noise).
  std::uint64_t seed = 1;
  ArmConditions arm;
  PatientConditions patient;
  ImageConditions image;
};

/// The breathing's angle at @p time_s: 2π f t + breathing_phase_rad (rad, not wrapped; f = rate / 60). The port
/// and the organs move as its sine.
double breathingAngle(const PatientConditions& patient, double time_s);

/// The ventilator's sync signal at @p time_s: the latest cycle onset reported by then and the period
/// (60 / breathing_rate_per_min). Cycle n starts where the breathing's phase 2π f t + breathing_phase_rad
/// crosses 2π n; each onset's timestamp carries a timing error ~ N(0, ventilator_sync_jitter_s²) drawn from
/// @p seed and n (deterministic). Invalid when the rate is 0. Pure: safe from any thread.
servo::VentilatorSync ventilatorSyncAt(const PatientConditions& patient, std::uint64_t seed, double time_s);

/// A named condition from models/conditions/NAME.yaml (ideal, realistic, harsh), or a YAML file path
/// (contains '/' or ends in .yaml). Fields not in the file keep the defaults of this header.
/// @throws ConditionsError
Conditions loadConditions(const std::string& name_or_path);
/// The same from YAML text (sections arm, patient, image; top-level name, seed).
/// @throws ConditionsError (unknown section or field, bad value); @p conditions is unchanged then.
void applyConditionsYaml(Conditions& conditions, const std::string& yaml_text);
/// "section.field=value" (e.g. "patient.wall_stiffness_n_per_m=800", "seed=3").
/// @throws ConditionsError; @p conditions is unchanged then.
void applyConditionOverride(Conditions& conditions, const std::string& assignment);
/// Every field as YAML (what loadConditions reads back).
std::string toYaml(const Conditions& conditions);
/// The names under models/conditions/.
std::vector<std::string> conditionNames();

}  // namespace pivot::sim
