pivot_add_test(NAME test_robot SOURCES test_robot_model.cpp test_kinematics.cpp test_ur5e.cpp
  LIBS pivot::robot orocos-kdl)
target_include_directories(test_robot PRIVATE ${PROJECT_SOURCE_DIR}/src/robot)  # kdl_chain.hpp
pivot_add_test(NAME test_robot_alloc SOURCES test_kinematics_alloc.cpp LIBS pivot::robot ALLOC)
add_test(NAME apps.fk_json COMMAND pivot fk --q start --json)
set_tests_properties(apps.fk_json PROPERTIES LABELS unit PASS_REGULAR_EXPRESSION "\"shaft_length\": 0\\.287")
add_test(NAME apps.fk_bad_q COMMAND pivot fk --q 1,2,x)
set_tests_properties(apps.fk_bad_q PROPERTIES LABELS unit WILL_FAIL TRUE)
add_test(NAME apps.fk_wrong_count COMMAND pivot fk --q 1,2,3)
set_tests_properties(apps.fk_wrong_count PROPERTIES LABELS unit WILL_FAIL TRUE)
add_test(NAME apps.fk_missing_robot COMMAND pivot fk --q start --robot does-not-exist.urdf)
set_tests_properties(apps.fk_missing_robot PROPERTIES LABELS unit WILL_FAIL TRUE)
