# GUI tests: the HTTP layer against a recording backend (unit: fast, deterministic; includes the attack
# mixes and the seeded request fuzzing), the API on the live simulator (integration), the page in Chromium
# driven by playwright-core (integration; needs web/node_modules from `npm ci` and /usr/bin/chromium).
pivot_add_test(NAME gui_http_server_test SOURCES http_server_test.cpp LIBS pivot_gui_http pivot_gui_client LABELS unit TIMEOUT 300)
pivot_add_test(NAME gui_request_fuzz_test SOURCES request_fuzz_test.cpp LIBS pivot_gui_http pivot_gui_client LABELS unit TIMEOUT 300)
pivot_add_test(NAME gui_api_test SOURCES api_test.cpp LIBS pivot_gui pivot_gui_client LABELS integration TIMEOUT 600)

find_program(PIVOT_NODE node)
find_program(PIVOT_CHROMIUM NAMES chromium chromium-browser)
if(PIVOT_NODE AND PIVOT_CHROMIUM AND EXISTS "${PROJECT_SOURCE_DIR}/web/node_modules/playwright-core")
  add_test(NAME gui.browser
    COMMAND ${PIVOT_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/browser.test.mjs
      --pivot $<TARGET_FILE:pivot> --chromium ${PIVOT_CHROMIUM} --out ${CMAKE_CURRENT_BINARY_DIR}/browser)
  set_tests_properties(gui.browser PROPERTIES LABELS integration TIMEOUT 600
    ENVIRONMENT "PIVOT_MODELS_DIR=${PIVOT_MODELS_SOURCE_DIR};PIVOT_WEB_DIR=${PROJECT_SOURCE_DIR}/web;NODE_PATH=${PROJECT_SOURCE_DIR}/web/node_modules")
else()
  message(WARNING "gui.browser test not registered: needs node, chromium and web/node_modules (scripts/setup)")
endif()

# STOP under the attack mixes on the live system, bounded: half scale, 5 STOPs per mix (about 20 s).
# Fails only when a STOP is not answered (latency figures: README, `pivot gui-load --attacks`).
add_test(NAME gui.load_attacks COMMAND pivot gui-load --attacks --attack-scale 0.5 --stops 5 --seconds 1 --no-realtime)
set_tests_properties(gui.load_attacks PROPERTIES LABELS integration TIMEOUT 300
  ENVIRONMENT "PIVOT_MODELS_DIR=${PIVOT_MODELS_SOURCE_DIR};PIVOT_WEB_DIR=${PROJECT_SOURCE_DIR}/web")
