find_package(Boost 1.74 REQUIRED COMPONENTS graph)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(yaml-cpp REQUIRED)
add_library(pivot_servo
  view_graph.cpp
  session.cpp
  task_filter.cpp
  breathing_compensator.cpp
  session_config.cpp)
add_library(pivot::servo ALIAS pivot_servo)
target_include_directories(pivot_servo PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(pivot_servo
  PUBLIC pivot::control pivot::vision pivot::robot ${OpenCV_LIBS}
  PRIVATE pivot_options Boost::graph yaml-cpp nlohmann_json::nlohmann_json Threads::Threads)
