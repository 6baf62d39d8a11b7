# Storz straight endoscope through the DeckLink capture (1080x1080 crop): the authors' ROS camera_calibration result
# (h_rcm_vs/config/decklink_storz_endoscope_calibrationdata/ost.yaml, 2021-05-19; docs/method.md §cameras). Read by the simulator
# (its raw endoscope frame is this camera scaled to endoscope_size_px) and by pivot's vision tests and
# benchmark. ROS camera_info layout.
image_width: 1080
image_height: 1080
camera_name: storz_straight_endoscope
camera_matrix:
  rows: 3
  cols: 3
  data: [690.18781, 0.0, 514.89903, 0.0, 690.49132, 550.98426, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.392587, 0.150600, -0.001278, -0.000242, 0.000000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [532.62012, 0.0, 512.87187, 0.0, 0.0, 533.74896, 548.52144, 0.0, 0.0, 0.0, 1.0, 0.0]
