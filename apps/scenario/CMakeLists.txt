# `pivot evaluate`'s statistics and outputs (no simulator: the trials are child processes).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
add_library(pivot_evaluation STATIC evaluation.cpp)
target_include_directories(pivot_evaluation PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pivot_evaluation PUBLIC opencv_core opencv_imgproc opencv_imgcodecs PRIVATE pivot_options nlohmann_json::nlohmann_json)
# The paper's clinical scenarios in the simulator (used by `pivot scenario` and its tests).
add_library(pivot_scenario STATIC scenario.cpp plot.cpp)
target_include_directories(pivot_scenario PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pivot_scenario PUBLIC pivot::runtime pivot::servo pivot::sim PRIVATE pivot_evaluation pivot_options nlohmann_json::nlohmann_json)
