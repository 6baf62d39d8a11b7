pivot_add_test(NAME test_runtime SOURCES test_runtime.cpp LIBS pivot::runtime ALLOC LABELS unit)
pivot_add_test(NAME test_runtime_vision SOURCES test_runtime_vision.cpp LIBS pivot::runtime LABELS integration)
