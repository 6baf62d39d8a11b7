# The runtime layer (docs/CONVENTIONS.md §layers): the one servo loop, its ports and the backend factory.
add_library(pivot_runtime
  ports.cpp
  recorder.cpp
  runtime.cpp)
add_library(pivot::runtime ALIAS pivot_runtime)
set_target_properties(pivot_runtime PROPERTIES EXPORT_NAME runtime)
target_include_directories(pivot_runtime PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(pivot_runtime
  PUBLIC pivot::servo pivot::robot pivot::vision Eigen3::Eigen Threads::Threads
  PRIVATE pivot_options)
