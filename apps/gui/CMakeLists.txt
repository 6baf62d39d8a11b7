# The browser GUI behind `pivot gui`: the HTTP layer (pivot_gui_http) and the live system (pivot_gui:
# simulator + servo session + threads). cpp-httplib: Debian's libcpp-httplib-dev, a compiled library with a
# pkg-config file (its Cflags carry the CPPHTTPLIB_*_SUPPORT defines the library was built with; the header
# must be compiled with the same ones).
include(GNUInstallDirs)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

add_library(pivot_gui_http STATIC http_server.cpp)
target_include_directories(pivot_gui_http PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pivot_gui_http PUBLIC PkgConfig::CPP_HTTPLIB nlohmann_json::nlohmann_json Threads::Threads PRIVATE pivot_options)
target_compile_definitions(pivot_gui_http PRIVATE PIVOT_WEB_SOURCE_DIR="${PROJECT_SOURCE_DIR}/web")

add_library(pivot_gui STATIC live_system.cpp)
target_link_libraries(pivot_gui PUBLIC pivot_gui_http pivot::runtime pivot::servo pivot::sim ${OpenCV_LIBS} PRIVATE pivot_options)

target_link_libraries(pivot PRIVATE pivot_gui)

# The page and the npm files it loads (only the dist files of the packages it uses, never node_modules).
install(FILES ${PROJECT_SOURCE_DIR}/web/index.html ${PROJECT_SOURCE_DIR}/web/app.js ${PROJECT_SOURCE_DIR}/web/style.css
  DESTINATION ${CMAKE_INSTALL_DATADIR}/pivot/web)
install(FILES ${PROJECT_SOURCE_DIR}/web/node_modules/uplot/dist/uPlot.esm.js
              ${PROJECT_SOURCE_DIR}/web/node_modules/uplot/dist/uPlot.min.css
  DESTINATION ${CMAKE_INSTALL_DATADIR}/pivot/web/vendor/uplot OPTIONAL)
