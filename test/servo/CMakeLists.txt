pivot_add_test(NAME test_servo SOURCES test_view_graph.cpp test_task_filter.cpp test_session.cpp LIBS pivot::servo)
