add_library(pivot_robot
  robot_model.cpp
  kinematics.cpp
  endoscope.cpp
  start_configuration.cpp)
add_library(pivot::robot ALIAS pivot_robot)
target_include_directories(pivot_robot PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(pivot_robot
  PUBLIC Eigen3::Eigen
  PRIVATE pivot_options orocos-kdl urdfdom::urdfdom_model)
# Where robot::modelsDirectory() looks after PIVOT_MODELS_DIR and the executable's ../share/pivot/models:
# the configured install location, then (a developer's build tree) the source tree.
target_compile_definitions(pivot_robot PRIVATE PIVOT_SOURCE_MODELS_DIR="${PIVOT_MODELS_SOURCE_DIR}"
  PIVOT_INSTALL_MODELS_DIR="${CMAKE_INSTALL_FULL_DATADIR}/pivot/models")
