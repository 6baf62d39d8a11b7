pivot_add_test(NAME test_vision
  SOURCES test_camera_model.cpp test_fov_circle.cpp test_preprocess.cpp test_homography.cpp test_calibration.cpp
  LIBS pivot::vision)
# Real-data suites that take seconds to minutes (53 full-resolution calibration images, 100 warps).
pivot_add_test(NAME test_vision_real
  SOURCES test_calibration_real.cpp test_fov_circle_real.cpp test_homography_real.cpp
  LIBS pivot::vision LABELS integration)
