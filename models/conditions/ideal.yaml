# The exact world: the arm is the controller's URDF tracking commands with a 5 ms first-order lag, the
# patient does not move, the image is the clean render (pivot's simulator before conditions existed).
arm:
  joint_offset_sigma_rad: 0
  link_length_sigma_m: 0
  hand_eye_translation_sigma_m: 0
  hand_eye_rotation_sigma_rad: 0
  dead_time_s: 0
  servo_natural_frequency_hz: 0
  measurement_period_s: 0
  encoder_resolution_rad: 0
  encoder_noise_sigma_rad: 0
  measure_external_torque: false
  torque_noise_sigma_nm: 0
  command_guard: false
patient:
  port_amplitude_m: 0
  organ_amplitude_m: 0
  wall_stiffness_n_per_m: 0
image:
  specular: 0
  exposure_time_s: 0
  black_level: 0
  ae_rate: 0
  fov_radius_scale: 1
  fov_centre_shift_x: 0
  jpeg_quality: 0
  texture_blur_px: 0
  haze: 0
