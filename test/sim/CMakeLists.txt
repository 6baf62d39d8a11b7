# World, arm, ports, ground truth: no rendering (also run under the sanitizers).
pivot_add_test(NAME test_sim_world SOURCES test_sim_world.cpp LIBS pivot::sim pivot::robot)
# Rendering and optics (headless GL), checked with the vision layer's circle detector and homography:
# integration only.
pivot_add_test(NAME test_sim_render SOURCES test_sim_render.cpp LIBS pivot::sim LABELS integration)
# MuJoCo's log goes to stderr and its errors become exceptions (issue 14); calls mju_* directly.
find_package(mujoco REQUIRED)
pivot_add_test(NAME test_sim_mujoco_log SOURCES test_sim_mujoco_log.cpp LIBS pivot::sim mujoco::mujoco)
# The conditions (errors of real hardware and patients) without rendering: unit.
pivot_add_test(NAME test_sim_conditions SOURCES test_sim_conditions.cpp LIBS pivot::sim pivot::robot)
# The conditions' image effects, rendered (headless GL): integration.
pivot_add_test(NAME test_sim_effects SOURCES test_sim_effects.cpp LIBS pivot::sim LABELS integration)
# Trocar following in closed loop on the realistic world (no rendering): integration.
pivot_add_test(NAME test_sim_trocar_following SOURCES test_sim_trocar_following.cpp
  LIBS pivot::sim pivot::control pivot::robot LABELS integration)
# The highlights' depth smoothing inside the footprint (an internal header of the simulator): unit.
find_package(OpenCV REQUIRED COMPONENTS core imgproc)
pivot_add_test(NAME test_sim_smoothing SOURCES test_sim_smoothing.cpp LIBS pivot::sim opencv_imgproc)
target_include_directories(test_sim_smoothing PRIVATE ${PROJECT_SOURCE_DIR}/src/sim)
