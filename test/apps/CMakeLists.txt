if(TARGET pivot_scenario)
  pivot_add_test(NAME test_scenarios SOURCES test_scenarios.cpp LIBS pivot_scenario LABELS integration TIMEOUT 1800)
  pivot_add_test(NAME test_servo_faults SOURCES test_servo_faults.cpp LIBS pivot::runtime pivot::sim LABELS integration TIMEOUT 900)
endif()
# The command line under careless input (issue 14): runs the pivot binary (integration: the binary is
# not built with the sanitizers' leak check in mind).
if(TARGET pivot AND TARGET pivot::vision AND TARGET pivot::sim)
  pivot_add_test(NAME test_cli_checks SOURCES test_cli_checks.cpp LABELS integration TIMEOUT 300)
  target_compile_definitions(test_cli_checks PRIVATE PIVOT_BINARY="$<TARGET_FILE:pivot>")
  add_dependencies(test_cli_checks pivot)
endif()
