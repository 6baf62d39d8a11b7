find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d flann video videoio)
find_package(yaml-cpp REQUIRED)
add_library(pivot_vision
  camera_model.cpp
  calibration.cpp
  undistort.cpp
  fov_circle.cpp
  crop.cpp
  preprocess.cpp
  homography.cpp
  direct_alignment.cpp
  target_tracker.cpp
  frame_source.cpp)
add_library(pivot::vision ALIAS pivot_vision)
target_include_directories(pivot_vision PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_include_directories(pivot_vision SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(pivot_vision
  PUBLIC Eigen3::Eigen ${OpenCV_LIBS}
  PRIVATE pivot_options yaml-cpp)
