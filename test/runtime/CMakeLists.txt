pivot_add_test(NAME test_runtime SOURCES test_runtime.cpp LIBS pivot::runtime ALLOC LABELS unit)
