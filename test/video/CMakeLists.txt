pivot_add_test(NAME test_video SOURCES test_video_backend.cpp LIBS pivot::video LABELS unit)

# `pivot run` on a recording (the camera backends registered in the app): the simulated arm on the wall clock,
# the shared sequence as the camera; it starts, runs 2 s and reports; bad input gets a clear error.
if(TARGET pivot::dds AND TARGET pivot::sim)
  set(video_cli_dir ${CMAKE_BINARY_DIR}/test/vision/cli_fixtures)
  # pivot run publishes its status on DDS: loopback only, a domain of its own.
  function(pivot_video_cli_test name)
    pivot_cli_test_named(video ${name} TIMEOUT 120 ENVIRONMENT "PIVOT_MODELS_DIR=${PIVOT_MODELS_SOURCE_DIR}"
      "ROS_DOMAIN_ID=97" "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/test/dds/cyclonedds-loopback.xml" ${ARGN})
  endfunction()
  set(video_data_dir ${PROJECT_SOURCE_DIR}/../shared/data)
  if(DEFINED ENV{PIVOT_TEST_DATA})
    set(video_data_dir $ENV{PIVOT_TEST_DATA})
  endif()
  set(video_seq ${video_data_dir}/laparoscopy/sequence_240x320)
  if(EXISTS ${video_seq})
    pivot_video_cli_test(run_sim_on_recording PASS "\"robot_link\": \"ok\"[^}]*\"state\": \"idle\""
      COMMAND pivot run --robot sim --camera video:${video_seq} --camera-info ${video_cli_dir}/camera_320x240.yaml
              --duration 2 --json)
  else()
    add_test(NAME video.cli.run_sim_on_recording COMMAND ${CMAKE_COMMAND} -E echo "real data 'laparoscopy/sequence_240x320' not found under ${video_data_dir}")
    set_tests_properties(video.cli.run_sim_on_recording PROPERTIES LABELS unit SKIP_REGULAR_EXPRESSION "not found under")
  endif()
  pivot_video_cli_test(run_missing_recording PASS "video:[^ ]*nope.avi: no such file or folder"
    COMMAND pivot run --robot sim --camera video:${video_cli_dir}/nope.avi --camera-info ${video_cli_dir}/camera_320x240.yaml --duration 1)
  pivot_video_cli_test(run_missing_recording_fails WILL_FAIL
    COMMAND pivot run --robot sim --camera video:${video_cli_dir}/nope.avi --camera-info ${video_cli_dir}/camera_320x240.yaml --duration 1)
  pivot_video_cli_test(run_recording_needs_camera_info PASS "needs --camera-info YAML"
    COMMAND pivot run --robot sim --camera video:${video_cli_dir}/nope.avi --duration 1)
  pivot_video_cli_test(run_unreadable_recording PASS "cannot open video|has no readable frame"
    COMMAND pivot run --robot sim --camera video:${video_cli_dir}/not_a_video.avi --camera-info ${video_cli_dir}/camera_320x240.yaml --duration 1)
endif()
