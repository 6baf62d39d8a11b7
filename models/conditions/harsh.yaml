# Worse than a well-calibrated theatre: larger calibration errors, a slower servo, deeper breathing,
# a stiffer wall, stronger highlights, longer exposure, heavier compression and some haze.
arm:
  joint_offset_sigma_rad: 8.7e-4       # 0.05 deg
  link_length_sigma_m: 0.0005
  hand_eye_translation_sigma_m: 0.0015
  hand_eye_rotation_sigma_rad: 0.0105  # 0.6 deg
  dead_time_s: 0.020
  servo_natural_frequency_hz: 8
  servo_damping_ratio: 0.7
  encoder_noise_sigma_rad: 2e-5
  torque_noise_sigma_nm: 0.15
patient:
  breathing_rate_per_min: 16
  port_amplitude_m: 0.004
  organ_amplitude_m: 0.004
  wall_stiffness_n_per_m: 1000
image:
  specular: 12
  exposure_time_s: 0.033
  black_level: 20
  jpeg_quality: 60
  texture_blur_px: 2.2
  haze: 0.15
