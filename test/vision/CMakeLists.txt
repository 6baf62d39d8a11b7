pivot_add_test(NAME test_vision
  SOURCES test_camera_model.cpp test_fov_circle.cpp test_preprocess.cpp test_homography.cpp test_calibration.cpp
          test_frame_source.cpp
  LIBS pivot::vision)
# Field-of-view circle on synthetic variants of the shared images (seconds).
pivot_add_test(NAME test_vision_circle_variants SOURCES test_fov_circle_variants.cpp LIBS pivot::vision)
# Verified homographies, direct refinement, target tracking on the shared images (seconds).
pivot_add_test(NAME test_vision_tracking SOURCES test_tracking_real.cpp LIBS pivot::vision)
# Real-data suites that take seconds to minutes (53 full-resolution calibration images, 100 warps).
pivot_add_test(NAME test_vision_real
  SOURCES test_calibration_real.cpp test_fov_circle_real.cpp test_homography_real.cpp
  LIBS pivot::vision LABELS integration)

# ---- command-line tools -------------------------------------------------------------------------------
# Bad-input fixtures, written at configure time (ASCII PGM needs no image tool).
set(cli_dir ${CMAKE_CURRENT_BINARY_DIR}/cli_fixtures)
file(MAKE_DIRECTORY ${cli_dir}/no_pattern)
function(pivot_write_pgm path width height value)
  math(EXPR count "${width} * ${height}")
  string(REPEAT "${value} " ${count} pixels)
  file(WRITE ${path} "P2\n${width} ${height}\n255\n${pixels}\n")
endfunction()
pivot_write_pgm(${cli_dir}/black.pgm 96 64 0)
pivot_write_pgm(${cli_dir}/uniform.pgm 96 64 128)
pivot_write_pgm(${cli_dir}/tiny.pgm 10 10 200)
pivot_write_pgm(${cli_dir}/no_pattern/a.pgm 96 64 0)
pivot_write_pgm(${cli_dir}/no_pattern/b.pgm 96 64 128)
file(WRITE ${cli_dir}/corrupt.png "this is not a PNG file")
file(WRITE ${cli_dir}/not_a_video.avi "this is not a video file")
file(WRITE ${cli_dir}/camera_320x240.yaml
  "image_width: 320\nimage_height: 240\ncamera_name: sequence\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
  "  data: [386.172, 0, 164.881, 0, 390.572, 135.814, 0, 0, 1]\ndistortion_model: plumb_bob\n"
  "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n")
file(WRITE ${cli_dir}/malformed.yaml "image_width: [1080\ncamera_matrix: {rows: 3\n")
file(WRITE ${cli_dir}/camera_96x64.yaml
  "image_width: 96\nimage_height: 64\ncamera_name: test\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
  "  data: [80, 0, 48, 0, 80, 32, 0, 0, 1]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n"
  "  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n")

function(pivot_cli_test name)
  pivot_cli_test_named(vision ${name} ${ARGN})
endfunction()

pivot_cli_test(circle_missing_file WILL_FAIL COMMAND pivot circle ${cli_dir}/does-not-exist.png)
pivot_cli_test(circle_corrupt_file WILL_FAIL COMMAND pivot circle ${cli_dir}/corrupt.png)
pivot_cli_test(circle_black_frame WILL_FAIL COMMAND pivot circle ${cli_dir}/black.pgm)
pivot_cli_test(circle_uniform_frame WILL_FAIL COMMAND pivot circle ${cli_dir}/uniform.pgm)
pivot_cli_test(circle_tiny_image WILL_FAIL COMMAND pivot circle ${cli_dir}/tiny.pgm)
pivot_cli_test(circle_black_json PASS "\"accepted\":false" COMMAND pivot circle --json ${cli_dir}/black.pgm)
pivot_cli_test(circle_malformed_yaml WILL_FAIL COMMAND pivot circle --camera ${cli_dir}/malformed.yaml --undistort ${cli_dir}/black.pgm)
pivot_cli_test(preprocess_malformed_yaml WILL_FAIL COMMAND pivot preprocess --camera ${cli_dir}/malformed.yaml ${cli_dir}/black.pgm --out ${cli_dir}/out.png)
pivot_cli_test(preprocess_black_frame WILL_FAIL COMMAND pivot preprocess --camera ${cli_dir}/camera_96x64.yaml ${cli_dir}/black.pgm --out ${cli_dir}/out.png)
pivot_cli_test(preprocess_black_status PASS "\"status\":\"no_circle\"" COMMAND pivot preprocess --json --camera ${cli_dir}/camera_96x64.yaml ${cli_dir}/black.pgm --out ${cli_dir}/out.png)
pivot_cli_test(preprocess_size_mismatch WILL_FAIL COMMAND pivot preprocess --camera ${cli_dir}/camera_96x64.yaml ${cli_dir}/tiny.pgm --out ${cli_dir}/out.png)
pivot_cli_test(preprocess_missing_file WILL_FAIL COMMAND pivot preprocess --camera ${cli_dir}/camera_96x64.yaml ${cli_dir}/nope.png --out ${cli_dir}/out.png)
pivot_cli_test(homography_missing_file WILL_FAIL COMMAND pivot homography ${cli_dir}/nope.png ${cli_dir}/black.pgm)
pivot_cli_test(homography_corrupt_file WILL_FAIL COMMAND pivot homography ${cli_dir}/corrupt.png ${cli_dir}/black.pgm)
pivot_cli_test(homography_black_frames WILL_FAIL COMMAND pivot homography ${cli_dir}/black.pgm ${cli_dir}/black.pgm)
pivot_cli_test(homography_black_status PASS "\"status\":\"too_few_features\"" COMMAND pivot homography --json ${cli_dir}/black.pgm ${cli_dir}/uniform.pgm)
pivot_cli_test(homography_tiny_status PASS "\"status\":\"invalid_image\"" COMMAND pivot homography --json ${cli_dir}/tiny.pgm ${cli_dir}/tiny.pgm)
pivot_cli_test(homography_bad_K WILL_FAIL COMMAND pivot homography --K 1,2,x ${cli_dir}/black.pgm ${cli_dir}/black.pgm)
pivot_cli_test(homography_bad_detector WILL_FAIL COMMAND pivot homography --detector surf ${cli_dir}/black.pgm ${cli_dir}/black.pgm)
pivot_cli_test(calibrate_pattern_never_found WILL_FAIL COMMAND pivot calibrate --images ${cli_dir}/no_pattern --square 0.025 --out ${cli_dir}/cal.yaml)
pivot_cli_test(calibrate_no_images WILL_FAIL COMMAND pivot calibrate --images ${cli_dir}/nothing-*.png --square 0.025 --out ${cli_dir}/cal.yaml)
pivot_cli_test(calibrate_bad_pattern WILL_FAIL COMMAND pivot calibrate --images ${cli_dir}/no_pattern --pattern 9by6 --square 0.025 --out ${cli_dir}/cal.yaml)

# With the real data (docs/method.md §real-data); absent data → the test is skipped, saying why.
set(data_dir ${PROJECT_SOURCE_DIR}/../shared/data)
if(DEFINED ENV{PIVOT_TEST_DATA})
  set(data_dir $ENV{PIVOT_TEST_DATA})
endif()
function(pivot_cli_data_test name needs)
  cmake_parse_arguments(C "" "PASS" "COMMAND" ${ARGN})
  if(EXISTS ${data_dir}/${needs})
    pivot_cli_test(${name} PASS "${C_PASS}" COMMAND ${C_COMMAND})
  else()
    add_test(NAME vision.cli.${name} COMMAND ${CMAKE_COMMAND} -E echo "real data '${needs}' not found under ${data_dir}")
    set_tests_properties(vision.cli.${name} PROPERTIES LABELS unit SKIP_REGULAR_EXPRESSION "not found under")
  endif()
endfunction()
set(seq ${data_dir}/laparoscopy/sequence_240x320)
set(calib ${data_dir}/storz_straight_calibration)
pivot_cli_data_test(homography_sequence laparoscopy/sequence_240x320 PASS "\"ok\":true"
  COMMAND pivot homography --json --K 386.172,390.572,164.881,135.814 ${seq}/frame_00.png ${seq}/frame_01.png)
pivot_cli_data_test(homography_orb laparoscopy/sequence_240x320 PASS "\"ok\":true"
  COMMAND pivot homography --json --detector orb ${seq}/frame_00.png ${seq}/frame_01.png)
pivot_cli_data_test(circle_calibration_image storz_straight_calibration PASS "\"accepted\":true"
  COMMAND pivot circle --json --camera ${calib}/ost.yaml --undistort ${calib}/left-0000.png)
pivot_cli_data_test(preprocess_calibration_image storz_straight_calibration PASS "\"ok\":true"
  COMMAND pivot preprocess --json --camera ${calib}/ost.yaml ${calib}/left-0000.png --out ${cli_dir}/left-0000-processed.png)
# pivot track on the shared sequence (processed frames): one JSON line per frame with its keys, then the summary.
pivot_cli_data_test(track_sequence laparoscopy/sequence_240x320
  PASS "\"frame\":19,[^\n]*\"ok\":true.*\"frames\":20,\"median_ms\":[0-9.e+-]+,\"ok\":20,\"p95_ms\""
  COMMAND pivot track --json --processed --camera ${cli_dir}/camera_320x240.yaml --target ${seq}/frame_00.png ${seq})
pivot_cli_data_test(track_sequence_glob_orb laparoscopy/sequence_240x320 PASS "\"frames\":10,"
  COMMAND pivot track --json --processed --detector orb --camera ${cli_dir}/camera_320x240.yaml --target ${seq}/frame_00.png "${seq}/frame_0?.png")
pivot_cli_data_test(track_target_other_size laparoscopy/sequence_240x320 PASS "target .* is 96x64, the camera is 320x240"
  COMMAND pivot track --processed --camera ${cli_dir}/camera_320x240.yaml --target ${cli_dir}/black.pgm ${seq})
pivot_cli_test(track_missing_source PASS "no such file or folder" COMMAND pivot track --camera ${cli_dir}/camera_320x240.yaml --target ${cli_dir}/black.pgm ${cli_dir}/nope.avi)
pivot_cli_test(track_missing_source_fails WILL_FAIL COMMAND pivot track --camera ${cli_dir}/camera_320x240.yaml --target ${cli_dir}/black.pgm ${cli_dir}/nope.avi)
pivot_cli_test(track_unreadable_video PASS "cannot open video|has no readable frame" COMMAND pivot track --camera ${cli_dir}/camera_320x240.yaml --target ${cli_dir}/black.pgm ${cli_dir}/not_a_video.avi)
pivot_cli_test(track_unreadable_video_fails WILL_FAIL COMMAND pivot track --camera ${cli_dir}/camera_320x240.yaml --target ${cli_dir}/black.pgm ${cli_dir}/not_a_video.avi)
pivot_cli_test(track_missing_camera WILL_FAIL COMMAND pivot track --camera ${cli_dir}/nope.yaml --target ${cli_dir}/black.pgm ${cli_dir}/no_pattern)
if(TARGET pivot::control)
  pivot_cli_data_test(homography_task_error laparoscopy/sequence_240x320 PASS "\"e_v\":\\[[^]]+\\],\"e_w\":\\["
    COMMAND pivot homography --json --K 386.172,390.572,164.881,135.814 ${seq}/frame_00.png ${seq}/frame_01.png)
endif()

# camera_info reader under bad input: range checks and seeded mutation (issue 14).
pivot_add_test(NAME test_vision_camera_info_fuzz SOURCES test_camera_info_fuzz.cpp LIBS pivot::vision)
