find_package(benchmark REQUIRED)
# Every bench_<layer>[_<layer>…]_*.cpp is one benchmark program linked to each named layer; those of a
# layer that is not built are skipped.
file(GLOB bench_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp")
foreach(source ${bench_sources})
  get_filename_component(name ${source} NAME_WE)
  string(REGEX REPLACE "^bench_([a-z]+).*" "\\1" layer ${name})
  if(NOT TARGET pivot::${layer})
    continue()
  endif()
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE pivot_options benchmark::benchmark pivot::${layer})
  string(REPLACE "_" ";" words ${name})
  foreach(word ${words})
    if(TARGET pivot::${word} AND NOT word STREQUAL layer)
      target_link_libraries(${name} PRIVATE pivot::${word})
    endif()
  endforeach()
  target_compile_definitions(${name} PRIVATE PIVOT_BENCH_DATA_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/data"
    PIVOT_BENCH_MODELS_DIR="${PIVOT_MODELS_SOURCE_DIR}")
endforeach()
if(TARGET bench_dds)
  target_compile_definitions(bench_dds PRIVATE
    PIVOT_BENCH_DDS_LOOPBACK_CONFIG="${PROJECT_SOURCE_DIR}/test/dds/cyclonedds-loopback.xml")
  if(PIVOT_BUILD_TESTS)
    # CI's short run of the DDS benchmark on loopback (figures printed, never asserted).
    add_test(NAME dds.bench_short COMMAND bench_dds)
    set_tests_properties(dds.bench_short PROPERTIES LABELS integration TIMEOUT 120
      ENVIRONMENT "PIVOT_BENCH_DDS_SECONDS=3;PIVOT_BENCH_DDS_STATES=500;PIVOT_MODELS_DIR=${PIVOT_MODELS_SOURCE_DIR}")
  endif()
endif()
# The KDL baseline of bench_robot reaches the chain through the robot layer's private header.
if(TARGET bench_robot)
  target_link_libraries(bench_robot PRIVATE orocos-kdl)
  target_include_directories(bench_robot PRIVATE ${PROJECT_SOURCE_DIR}/src/robot)
endif()
