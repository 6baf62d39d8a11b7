# The browser GUI behind `pivot gui`: the HTTP layer (pivot_gui_http: Boost.Beast on Asio, header-only
# from Debian's libboost-dev), its client side for tests and `pivot gui-load` (pivot_gui_client), and the
# live system (pivot_gui: simulator + servo session + threads).
include(GNUInstallDirs)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)
find_package(Boost 1.74 REQUIRED)

add_library(pivot_gui_http STATIC http_server.cpp request_checks.cpp)
target_include_directories(pivot_gui_http PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pivot_gui_http PUBLIC nlohmann_json::nlohmann_json Threads::Threads PRIVATE Boost::headers pivot_options)
target_compile_definitions(pivot_gui_http PRIVATE PIVOT_WEB_SOURCE_DIR="${PROJECT_SOURCE_DIR}/web")

# A small blocking HTTP/WebSocket client and the attack mixes of `pivot gui-load` (loopback only).
add_library(pivot_gui_client STATIC http_client.cpp load_attacks.cpp)
target_include_directories(pivot_gui_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pivot_gui_client PUBLIC nlohmann_json::nlohmann_json Threads::Threads PRIVATE Boost::headers pivot_options)

# Under the sanitizers (a Debug -O1 build) the Boost.Beast files are compiled at -O0: -O1 takes 1.7× as long
# on Beast's inlined templates (about 170 s against 100 s each, 2-core machine), and their tests move a few kB.
if(PIVOT_SANITIZE)
  set_source_files_properties(http_server.cpp http_client.cpp PROPERTIES COMPILE_OPTIONS -O0)
endif()

add_library(pivot_gui STATIC live_system.cpp)
target_link_libraries(pivot_gui PUBLIC pivot_gui_http pivot::runtime pivot::servo pivot::sim ${OpenCV_LIBS} PRIVATE pivot_options)

target_link_libraries(pivot PRIVATE pivot_gui pivot_gui_client)
target_compile_definitions(pivot PRIVATE PIVOT_HAVE_GUI=1)
# The live system also builds DDS backends by name (pivot run --gui) when the dds layer is built.
if(TARGET pivot::dds)
  target_link_libraries(pivot_gui PRIVATE pivot::dds)
  target_compile_definitions(pivot_gui PRIVATE PIVOT_GUI_HAVE_DDS=1)
endif()
# … and recordings / capture devices as the camera (video:FILE, v4l2:DEV).
if(TARGET pivot::video)
  target_link_libraries(pivot_gui PRIVATE pivot::video)
  target_compile_definitions(pivot_gui PRIVATE PIVOT_GUI_HAVE_VIDEO=1)
endif()

# The page and the npm files it loads (only the dist files of the packages it uses, never node_modules).
install(FILES ${PROJECT_SOURCE_DIR}/web/index.html ${PROJECT_SOURCE_DIR}/web/app.js ${PROJECT_SOURCE_DIR}/web/style.css
  DESTINATION ${CMAKE_INSTALL_DATADIR}/pivot/web)
install(FILES ${PROJECT_SOURCE_DIR}/web/node_modules/uplot/dist/uPlot.esm.js
              ${PROJECT_SOURCE_DIR}/web/node_modules/uplot/dist/uPlot.min.css
  DESTINATION ${CMAKE_INSTALL_DATADIR}/pivot/web/vendor/uplot OPTIONAL)
