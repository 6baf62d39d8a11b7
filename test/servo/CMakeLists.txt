pivot_add_test(NAME test_servo SOURCES test_view_graph.cpp test_task_filter.cpp test_session.cpp test_breathing_compensator.cpp test_session_config.cpp LIBS pivot::servo)
pivot_add_test(NAME test_servo_graph_files SOURCES test_view_graph_files.cpp LIBS pivot::servo)
