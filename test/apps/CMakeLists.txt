if(TARGET pivot_scenario)
  pivot_add_test(NAME test_scenarios SOURCES test_scenarios.cpp LIBS pivot_scenario LABELS integration TIMEOUT 1800)
  pivot_add_test(NAME test_servo_faults SOURCES test_servo_faults.cpp LIBS pivot::runtime pivot::sim LABELS integration TIMEOUT 900)
endif()
