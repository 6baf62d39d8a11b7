add_library(pivot_control
  homography_task.cpp
  rcm_controller.cpp
  svd.cpp
  trocar_follower.cpp)
add_library(pivot::control ALIAS pivot_control)
target_include_directories(pivot_control PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(pivot_control
  PUBLIC pivot::robot
  PRIVATE pivot_options)
