# World, arm, ports, ground truth: no rendering (also run under the sanitizers).
pivot_add_test(NAME test_sim_world SOURCES test_sim_world.cpp LIBS pivot::sim pivot::robot)
# Rendering and optics (headless GL): integration only.
set(sim_render_libs pivot::sim)
if(TARGET pivot::vision)
  list(APPEND sim_render_libs pivot::vision)
endif()
pivot_add_test(NAME test_sim_render SOURCES test_sim_render.cpp LIBS ${sim_render_libs} LABELS integration)
if(TARGET pivot::vision)
  target_compile_definitions(test_sim_render PRIVATE PIVOT_SIM_TEST_HAS_VISION=1)
endif()
