find_package(GTest REQUIRED)
include(GoogleTest)

# The tests mirror the source folders: tests/sim, tests/analysis, tests/io, tests/run and tests/app make the
# fast unit binary (label "unit"); tests/render and tests/server have their own binaries (label
# "unit"); the long validations against closed forms (tests/physics, label "physics") are a
# separate binary so that `ctest -L unit` stays quick.
file(GLOB_RECURSE UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sim/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/analysis/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/io/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/run/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/app/*.cpp)
file(GLOB PHYSICS_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/physics/*.cpp)

add_executable(hopper_unit_tests ${UNIT_TESTS})
hopper_target(hopper_unit_tests)
target_link_libraries(hopper_unit_tests PRIVATE hopper_app GTest::gtest GTest::gtest_main)
target_compile_definitions(hopper_unit_tests PRIVATE HOPPER_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  HOPPER_BINARY="$<TARGET_FILE:hopper>")
add_dependencies(hopper_unit_tests hopper)
# Short OpenMP barrier spins, as the hopper binary sets for itself (app/main.cpp).
# The tests that time a stop (within a second) run alone: under ctest -j2 on 2 cores another
# test's work would be timed with them.
set(HOPPER_TIMED_UNIT_TESTS "StopLatency.*:DiskBudget.*:RunSignal.*")
gtest_discover_tests(hopper_unit_tests TEST_FILTER "-${HOPPER_TIMED_UNIT_TESTS}"
  PROPERTIES LABELS unit ENVIRONMENT GOMP_SPINCOUNT=10000
  ENVIRONMENT_MODIFICATION "DISPLAY=unset:" DISCOVERY_TIMEOUT 60)
gtest_discover_tests(hopper_unit_tests TEST_FILTER "${HOPPER_TIMED_UNIT_TESTS}"
  PROPERTIES LABELS unit RUN_SERIAL TRUE ENVIRONMENT GOMP_SPINCOUNT=10000
  ENVIRONMENT_MODIFICATION "DISPLAY=unset:" DISCOVERY_TIMEOUT 60)

add_executable(hopper_physics_tests ${PHYSICS_TESTS})
hopper_target(hopper_physics_tests)
target_link_libraries(hopper_physics_tests PRIVATE hopper_app GTest::gtest GTest::gtest_main)
target_compile_definitions(hopper_physics_tests PRIVATE HOPPER_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  HOPPER_BINARY="$<TARGET_FILE:hopper>")
add_dependencies(hopper_physics_tests hopper)
# One ctest entry for the whole physics binary: its suites share expensive runs (the small
# hopper is run once for four checks), which per-test processes would repeat.
add_test(NAME physics COMMAND hopper_physics_tests)
set_tests_properties(physics PROPERTIES LABELS physics ENVIRONMENT GOMP_SPINCOUNT=10000
  TIMEOUT 1800)

# render/ tests: their own binary, so that a broken server test does not break them. No DISPLAY:
# the images are drawn through OSMesa alone.
file(GLOB RENDER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/render/*.cpp)
add_executable(hopper_render_tests ${RENDER_TESTS})
hopper_target(hopper_render_tests)
target_link_libraries(hopper_render_tests PRIVATE hopper_app hopper_render ${VTK_LIBRARIES}
  GTest::gtest GTest::gtest_main)
target_compile_definitions(hopper_render_tests PRIVATE HOPPER_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(hopper_render_tests PROPERTIES LABELS unit
  ENVIRONMENT_MODIFICATION "DISPLAY=unset:" DISCOVERY_TIMEOUT 60)

# server/ tests: the service in-process on a free loopback port (tiny scenes, well under a
# minute), plus `hopper serve` as a process for the signal test.
file(GLOB SERVER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/server/*.cpp)
add_executable(hopper_server_tests ${SERVER_TESTS})
hopper_target(hopper_server_tests)
target_link_libraries(hopper_server_tests PRIVATE hopper_server PkgConfig::HTTPLIB GTest::gtest
  GTest::gtest_main)
target_compile_definitions(hopper_server_tests PRIVATE HOPPER_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  HOPPER_BINARY="$<TARGET_FILE:hopper>")
add_dependencies(hopper_server_tests hopper)
set(HOPPER_TIMED_SERVER_TESTS "Limits.*:Hostile.*")
gtest_discover_tests(hopper_server_tests TEST_FILTER "-${HOPPER_TIMED_SERVER_TESTS}"
  PROPERTIES LABELS unit ENVIRONMENT GOMP_SPINCOUNT=10000
  ENVIRONMENT_MODIFICATION "DISPLAY=unset:" DISCOVERY_TIMEOUT 60)
gtest_discover_tests(hopper_server_tests TEST_FILTER "${HOPPER_TIMED_SERVER_TESTS}"
  PROPERTIES LABELS unit RUN_SERIAL TRUE ENVIRONMENT GOMP_SPINCOUNT=10000
  ENVIRONMENT_MODIFICATION "DISPLAY=unset:" DISCOVERY_TIMEOUT 60)

# The dashboard in Debian's Chromium (playwright-core from tests/browser/package-lock.json):
# `hopper serve` on a free port, a run started from the form, the bar moving, an image shown.
add_test(NAME browser COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh $<TARGET_FILE:hopper>)
set_tests_properties(browser PROPERTIES LABELS browser TIMEOUT 400
  ENVIRONMENT GOMP_SPINCOUNT=10000 ENVIRONMENT_MODIFICATION "DISPLAY=unset:")
# The plots (web_static/plots.js): two runs through the service, each plot following the running
# one, the movie, a probe click, the comparison; saves out/dashboard-plots.png.
add_test(NAME browser_plots COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh
  $<TARGET_FILE:hopper> plots.test.mjs)
set_tests_properties(browser_plots PROPERTIES LABELS browser TIMEOUT 500
  ENVIRONMENT GOMP_SPINCOUNT=10000 ENVIRONMENT_MODIFICATION "DISPLAY=unset:")
# The token (hopper serve --token): asked once by the page, kept for the tab's session.
add_test(NAME browser_token COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh
  $<TARGET_FILE:hopper> token.test.mjs)
set_tests_properties(browser_token PROPERTIES LABELS browser TIMEOUT 200
  ENVIRONMENT GOMP_SPINCOUNT=10000 ENVIRONMENT_MODIFICATION "DISPLAY=unset:")
