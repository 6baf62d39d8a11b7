# The dds backend layer: ROS 2-compatible topics on Eclipse Cyclone DDS (C API), types from the IDL
# in idl/ (ROS 2's IDL mapping), compiled by idlc. Public headers expose no DDS types.
find_package(CycloneDDS CONFIG QUIET)
if(NOT CycloneDDS_FOUND)
  message(STATUS "pivot: Cyclone DDS not found, the dds layer is not built")
  return()
endif()
find_package(OpenCV REQUIRED COMPONENTS core imgproc)

idlc_generate(TARGET pivot_dds_idl
  FILES idl/builtin_interfaces.idl idl/std_msgs.idl idl/sensor_msgs.idl idl/lbr_fri_idl.idl idl/pivot_msgs.idl
  INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}/idl
  DEFAULT_EXTENSIBILITY final)

add_library(pivot_dds
  transport.cpp
  domain.cpp
  command_guard.cpp
  robot_backends.cpp
  camera_backend.cpp
  ventilator_backend.cpp
  peers.cpp
  sim_process.cpp)
add_library(pivot::dds ALIAS pivot_dds)
target_include_directories(pivot_dds
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR})
# The generated type descriptors are compiled into the library (pivot_dds_idl is an INTERFACE target of
# sources, not something to install).
get_target_property(pivot_dds_idl_sources pivot_dds_idl INTERFACE_SOURCES)
target_sources(pivot_dds PRIVATE ${pivot_dds_idl_sources})
add_dependencies(pivot_dds pivot_dds_idl_generate)
target_link_libraries(pivot_dds
  PUBLIC pivot::servo pivot::vision pivot::robot ${OpenCV_LIBS}
  PRIVATE pivot_options CycloneDDS::ddsc Threads::Threads)
# find_package(pivot) finds Cyclone DDS for the static pivot::dds (the top-level CMakeLists.txt).
if(TARGET pivot::runtime)
  # registerBackends needs the runtime's factory and WallClock.
  target_sources(pivot_dds PRIVATE register_backends.cpp)
  target_link_libraries(pivot_dds PUBLIC pivot::runtime)
  target_compile_definitions(pivot_dds PUBLIC PIVOT_DDS_HAVE_RUNTIME=1)
endif()
# For the layer's own tests (byte layouts, fake peers): the internal headers and the generated types.
add_library(pivot_dds_internal INTERFACE)
target_include_directories(pivot_dds_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(pivot_dds_internal INTERFACE pivot::dds CycloneDDS::ddsc)
add_dependencies(pivot_dds_internal pivot_dds_idl_generate)
