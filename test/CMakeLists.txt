find_package(GTest REQUIRED)
include(GoogleTest)

# Shared test support: the finite-difference Jacobian harness, test-data lookup, allocation counting.
add_library(pivot_test_support INTERFACE)
target_include_directories(pivot_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(pivot_test_support INTERFACE GTest::gtest Eigen3::Eigen pivot_options)
target_compile_definitions(pivot_test_support INTERFACE
  PIVOT_TEST_DATA_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/data"
  PIVOT_TEST_MODELS_DIR="${PIVOT_MODELS_SOURCE_DIR}")

# A command-line test named PREFIX.cli.NAME (label unit): COMMAND runs; WILL_FAIL expects a non-zero exit,
# PASS a regular expression in the output; TIMEOUT and ENVIRONMENT ("K=V" items) are optional.
function(pivot_cli_test_named prefix name)
  cmake_parse_arguments(C "WILL_FAIL" "PASS;TIMEOUT" "COMMAND;ENVIRONMENT" ${ARGN})
  set(test ${prefix}.cli.${name})
  add_test(NAME ${test} COMMAND ${C_COMMAND})
  set_tests_properties(${test} PROPERTIES LABELS unit)
  if(C_TIMEOUT)
    set_tests_properties(${test} PROPERTIES TIMEOUT ${C_TIMEOUT})
  endif()
  if(C_ENVIRONMENT)
    set_tests_properties(${test} PROPERTIES ENVIRONMENT "${C_ENVIRONMENT}")
  endif()
  if(C_WILL_FAIL)
    set_tests_properties(${test} PROPERTIES WILL_FAIL TRUE)
  endif()
  if(C_PASS)
    set_tests_properties(${test} PROPERTIES PASS_REGULAR_EXPRESSION "${C_PASS}")
  endif()
endfunction()

# Counts every heap allocation (malloc family); link only into allocation tests.
add_library(pivot_alloc_counter OBJECT support/alloc_counter.cpp)
target_link_libraries(pivot_alloc_counter PRIVATE pivot_options)

# pivot_add_test(NAME name SOURCES ... LIBS ... [LABELS unit|integration ...] [ALLOC])
# `unit` tests also run under the sanitizers; `integration` tests (closed loops, rendering) only in the
# normal build.
# With PIVOT_TEST_LABELS set (e.g. `unit` for the sanitizer build), a test without one of those labels is
# still defined but excluded from the default build and not registered.
set(PIVOT_TEST_LABELS "" CACHE STRING "Build and register only the GoogleTest suites with one of these labels (empty: all)")
function(pivot_add_test)
  cmake_parse_arguments(T "ALLOC" "NAME;TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT T_LABELS)
    set(T_LABELS unit)
  endif()
  set(wanted TRUE)
  if(PIVOT_TEST_LABELS)
    set(wanted FALSE)
    foreach(label IN LISTS T_LABELS)
      if(label IN_LIST PIVOT_TEST_LABELS)
        set(wanted TRUE)
      endif()
    endforeach()
  endif()
  if(wanted)
    add_executable(${T_NAME} ${T_SOURCES})
  else()
    add_executable(${T_NAME} EXCLUDE_FROM_ALL ${T_SOURCES})
  endif()
  target_link_libraries(${T_NAME} PRIVATE pivot_test_support GTest::gtest_main ${T_LIBS})
  if(T_ALLOC)
    target_sources(${T_NAME} PRIVATE $<TARGET_OBJECTS:pivot_alloc_counter>)
  endif()
  if(NOT wanted)
    return()
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  gtest_discover_tests(${T_NAME} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS "${T_LABELS}" TIMEOUT ${T_TIMEOUT}
    ENVIRONMENT "PIVOT_MODELS_DIR=${PIVOT_MODELS_SOURCE_DIR}")
endfunction()

foreach(layer robot control vision servo runtime video sim dds gui apps)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${layer}/CMakeLists.txt")
    if(layer STREQUAL "video" AND NOT TARGET pivot::video)
      continue()
    endif()
    if(layer STREQUAL "sim" AND NOT TARGET pivot::sim)
      continue()
    endif()
    if(layer STREQUAL "dds" AND NOT TARGET pivot::dds)
      continue()
    endif()
    if(layer STREQUAL "gui" AND (NOT PIVOT_BUILD_GUI OR NOT TARGET pivot::sim))
      continue()
    endif()
    add_subdirectory(${layer})
  endif()
endforeach()

# The repository cites only itself: docs/method.md anchors and equation labels exist, nothing points outside.
add_test(NAME docs.citations
  COMMAND ${CMAKE_COMMAND} -DPIVOT_ROOT=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/docs/check_citations.cmake)
set_tests_properties(docs.citations PROPERTIES LABELS unit TIMEOUT 60)
