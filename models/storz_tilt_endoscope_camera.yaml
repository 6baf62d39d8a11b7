# Storz tilt endoscope through the DeckLink capture (1000x1000 crop): the authors' ROS camera_calibration result
# (h_rcm_vs/config/decklink_storz_tilt_endoscope_calibrationdata/ost.yaml, 2021-05-24; docs/method.md §cameras). Read by the simulator
# (its raw endoscope frame is this camera scaled to endoscope_size_px) and by pivot's vision tests and
# benchmark. ROS camera_info layout.
image_width: 1000
image_height: 1000
camera_name: storz_tilt_endoscope
camera_matrix:
  rows: 3
  cols: 3
  data: [1023.50924, 0.0, 503.74181, 0.0, 1030.38833, 519.45660, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.555590, 0.146052, 0.007004, -0.001259, 0.000000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [840.5144, 0.0, 503.38259, 0.0, 0.0, 842.98529, 542.47834, 0.0, 0.0, 0.0, 1.0, 0.0]
