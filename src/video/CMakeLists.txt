# The video backend: camera ports for the runtime on OpenCV's VideoCapture (include/pivot/video/backend.hpp).
find_package(OpenCV REQUIRED COMPONENTS core videoio)
add_library(pivot_video video_backend.cpp)
add_library(pivot::video ALIAS pivot_video)
set_target_properties(pivot_video PROPERTIES EXPORT_NAME video)
target_include_directories(pivot_video PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(pivot_video PUBLIC pivot::runtime pivot::vision PRIVATE pivot_options Threads::Threads)
