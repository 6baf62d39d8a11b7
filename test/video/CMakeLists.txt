pivot_add_test(NAME test_video SOURCES test_video_backend.cpp LIBS pivot::video LABELS unit)
