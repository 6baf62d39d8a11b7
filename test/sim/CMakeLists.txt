# World, arm, ports, ground truth: no rendering (also run under the sanitizers).
pivot_add_test(NAME test_sim_world SOURCES test_sim_world.cpp LIBS pivot::sim pivot::robot)
# Rendering and optics (headless GL), checked with the vision layer's circle detector and homography:
# integration only.
pivot_add_test(NAME test_sim_render SOURCES test_sim_render.cpp LIBS pivot::sim LABELS integration)
# MuJoCo's log goes to stderr and its errors become exceptions (issue 14); calls mju_* directly.
find_package(mujoco REQUIRED)
pivot_add_test(NAME test_sim_mujoco_log SOURCES test_sim_mujoco_log.cpp LIBS pivot::sim mujoco::mujoco)
