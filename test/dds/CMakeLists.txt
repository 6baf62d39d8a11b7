# DDS tests run on loopback only (cyclonedds-loopback.xml), each on a domain id of its own.
set(PIVOT_DDS_LOOPBACK_CONFIG "${CMAKE_CURRENT_SOURCE_DIR}/cyclonedds-loopback.xml")
pivot_add_test(NAME test_dds_layout SOURCES test_dds_layout.cpp LIBS pivot_dds_internal)
target_compile_definitions(test_dds_layout PRIVATE PIVOT_DDS_LOOPBACK_CONFIG="${PIVOT_DDS_LOOPBACK_CONFIG}")
pivot_add_test(NAME test_dds_robot SOURCES test_dds_robot.cpp LIBS pivot_dds_internal pivot::robot)
target_compile_definitions(test_dds_robot PRIVATE PIVOT_DDS_LOOPBACK_CONFIG="${PIVOT_DDS_LOOPBACK_CONFIG}")
pivot_add_test(NAME test_dds_camera SOURCES test_dds_camera.cpp LIBS pivot_dds_internal pivot::robot)
target_compile_definitions(test_dds_camera PRIVATE PIVOT_DDS_LOOPBACK_CONFIG="${PIVOT_DDS_LOOPBACK_CONFIG}")
pivot_add_test(NAME test_dds_status SOURCES test_dds_status.cpp LIBS pivot_dds_internal)
target_compile_definitions(test_dds_status PRIVATE PIVOT_DDS_LOOPBACK_CONFIG="${PIVOT_DDS_LOOPBACK_CONFIG}")
pivot_add_test(NAME test_dds_factory SOURCES test_dds_factory.cpp LIBS pivot_dds_internal)
target_compile_definitions(test_dds_factory PRIVATE PIVOT_DDS_LOOPBACK_CONFIG="${PIVOT_DDS_LOOPBACK_CONFIG}")
pivot_add_test(NAME test_dds_ventilator SOURCES test_dds_ventilator.cpp LIBS pivot_dds_internal pivot::robot)
target_compile_definitions(test_dds_ventilator PRIVATE PIVOT_DDS_LOOPBACK_CONFIG="${PIVOT_DDS_LOOPBACK_CONFIG}")
if(TARGET pivot::sim)
  # The simulator served over DDS, in a child process (the pivot program).
  pivot_add_test(NAME test_dds_sim_serve SOURCES test_dds_sim_serve.cpp LIBS pivot_dds_internal pivot::robot
    LABELS integration TIMEOUT 300)
  target_compile_definitions(test_dds_sim_serve PRIVATE PIVOT_DDS_LOOPBACK_CONFIG="${PIVOT_DDS_LOOPBACK_CONFIG}"
    PIVOT_EXECUTABLE="$<TARGET_FILE:pivot>")
  add_dependencies(test_dds_sim_serve pivot)
  # pivot sim-serve and pivot run as separate processes; the test only on the bus.
  pivot_add_test(NAME test_dds_faults SOURCES test_dds_faults.cpp LIBS pivot_dds_internal LABELS integration TIMEOUT 300)
  target_compile_definitions(test_dds_faults PRIVATE PIVOT_DDS_LOOPBACK_CONFIG="${PIVOT_DDS_LOOPBACK_CONFIG}"
    PIVOT_EXECUTABLE="$<TARGET_FILE:pivot>")
  add_dependencies(test_dds_faults pivot)
  # pivot scenario --dds: the protocol with the simulator in a child process, over DDS only.
  pivot_add_test(NAME test_dds_scenario SOURCES test_dds_scenario.cpp LIBS nlohmann_json::nlohmann_json
    LABELS integration TIMEOUT 300)
  target_compile_definitions(test_dds_scenario PRIVATE PIVOT_DDS_LOOPBACK_CONFIG="${PIVOT_DDS_LOOPBACK_CONFIG}"
    PIVOT_EXECUTABLE="$<TARGET_FILE:pivot>")
  add_dependencies(test_dds_scenario pivot)
endif()
if(TARGET pivot)
  # A ventilator backend name that does not exist is refused before anything waits for the robot.
  pivot_cli_test_named(dds run_unknown_ventilator TIMEOUT 30 COMMAND pivot run --ventilator serial:/dev/ttyS0 --wait 0.2
    PASS "unknown ventilator backend 'serial:/dev/ttyS0' \\(known: none, ros2\\)")
endif()
