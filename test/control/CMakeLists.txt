pivot_add_test(NAME test_control
  SOURCES test_homography_task.cpp test_rcm_jacobian.cpp test_rcm_controller.cpp
  LIBS pivot::control)
pivot_add_test(NAME test_control_alloc SOURCES test_rcm_controller_alloc.cpp LIBS pivot::control ALLOC)
pivot_add_test(NAME test_control_closed_loop SOURCES test_closed_loop.cpp LIBS pivot::control
  LABELS integration TIMEOUT 300)
pivot_add_test(NAME test_trocar_follower SOURCES test_trocar_follower.cpp LIBS pivot::control)
