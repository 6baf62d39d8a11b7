# The MuJoCo simulator layer (docs/CONVENTIONS.md §layers). Headless GL (EGL, else OSMesa) is opened at run time,
# so only the headers are needed at build time.
find_package(mujoco REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)

add_library(pivot_sim
  simulation.cpp
  conditions.cpp
  scene.cpp
  optics.cpp
  smoothing.cpp
  texture.cpp
  gl_context.cpp
  sim_backend.cpp)
add_library(pivot::sim ALIAS pivot_sim)
target_include_directories(pivot_sim PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(pivot_sim
  PUBLIC pivot::runtime pivot::robot pivot::vision Eigen3::Eigen opencv_core
  PRIVATE pivot_options mujoco::mujoco urdfdom::urdfdom_model opencv_imgproc opencv_imgcodecs yaml-cpp ${CMAKE_DL_LIBS})
