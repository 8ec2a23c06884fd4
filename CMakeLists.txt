cmake_minimum_required(VERSION 3.20)
project(hopper LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(HOPPER_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined or thread")
option(HOPPER_NATIVE "Tune for this machine's CPU (-march=native)" ON)
# fuzz/: libFuzzer targets (scripts/fuzz.sh builds them with clang, ASan and UBSan).
option(HOPPER_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS CXX)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

# Warnings as errors on the project's own code only.
set(HOPPER_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion -Werror)
# sqrt without errno: no branch to the library call after every square root in the contact
# law (results are the same; NaN is still caught by the blow-up checks).
# No contraction of a * b + c into a fused multiply-add: whether GCC contracts depends on the
# instructions the target has (-march=native or not) and on how a template was inlined in the
# translation unit that instantiated it, so results would differ between machines, between
# the portable and the native build, and even between two programs linking the same library
# (the test binary's copy of an inline contact-law instantiation against hopper's).
# HOPPER_FP_CONTRACT=fast builds the contracted variant, only to measure what "off" costs
# (bench/results/determinism-cost-*.md); results then depend on the machine and the build.
set(HOPPER_FP_CONTRACT "off" CACHE STRING "-ffp-contract= (off: the same bits everywhere)")
set(HOPPER_OPT -fno-math-errno -ffp-contract=${HOPPER_FP_CONTRACT})
if(CMAKE_BUILD_TYPE STREQUAL "Release" AND HOPPER_NATIVE)
  list(APPEND HOPPER_OPT -march=native)
endif()
if(HOPPER_SANITIZE)
  # GCC 12 reports false maybe-uninitialized warnings inside libstdc++ (std::regex, std::function)
  # once sanitizers change inlining; the sanitizer build is for run-time errors.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    list(APPEND HOPPER_WARNINGS -Wno-maybe-uninitialized)
  endif()
  add_compile_options(-fsanitize=${HOPPER_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${HOPPER_SANITIZE})
  # Tests that time things (a stop within a second) allow for the sanitizers' slowdown.
  add_compile_definitions(HOPPER_SANITIZED=1)
endif()

if(HOPPER_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "HOPPER_FUZZ needs clang: cmake -DCMAKE_CXX_COMPILER=clang++ ...")
  endif()
  # Coverage for the fuzzer in every library; clang's warnings differ from GCC's, whose build
  # keeps them errors.
  add_compile_options(-fsanitize=fuzzer-no-link)
  list(APPEND HOPPER_WARNINGS -Wno-error)
endif()

function(hopper_target t)
  target_compile_options(${t} PRIVATE ${HOPPER_WARNINGS} ${HOPPER_OPT})
  target_include_directories(${t} PUBLIC ${CMAKE_SOURCE_DIR})
endfunction()

# scene/: the Scene value, every section of it (header-only, standard library only).
add_library(hopper_scene INTERFACE)
target_include_directories(hopper_scene INTERFACE ${CMAKE_SOURCE_DIR})

# sim/: the DEM engine. Standard library, Eigen and OpenMP only.
file(GLOB_RECURSE SIM_SOURCES CONFIGURE_DEPENDS sim/*.cpp)
add_library(hopper_sim STATIC ${SIM_SOURCES})
hopper_target(hopper_sim)
target_link_libraries(hopper_sim PUBLIC hopper_scene Eigen3::Eigen OpenMP::OpenMP_CXX Threads::Threads)

# analysis/: what is computed from snapshots (packing measures; the averaging arrives here).
file(GLOB_RECURSE ANALYSIS_SOURCES CONFIGURE_DEPENDS analysis/*.cpp)
add_library(hopper_analysis STATIC ${ANALYSIS_SOURCES})
hopper_target(hopper_analysis)
target_link_libraries(hopper_analysis PUBLIC hopper_sim)

# io/: scene JSON, run directory files, HDF5. The only place JSON and HDF5 appear.
file(GLOB_RECURSE IO_SOURCES CONFIGURE_DEPENDS io/*.cpp)
add_library(hopper_io STATIC ${IO_SOURCES})
hopper_target(hopper_io)
target_include_directories(hopper_io SYSTEM PUBLIC ${HDF5_INCLUDE_DIRS})
target_link_libraries(hopper_io PUBLIC hopper_analysis nlohmann_json::nlohmann_json ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})

# render/: off-screen images (OSMesa through VTK) and VTK XML files. The only place VTK and
# OSMesa appear. OSMesa is linked before VTK: render/osmesa_context.cpp routes GLEW's GLX
# look-ups to it (shared/notes/RENDERING.md).
# Debian's VTK exports a VTK::mpi target naming MPI::MPI_C even when no module used needs MPI.
if(NOT TARGET MPI::MPI_C)
  find_package(MPI QUIET COMPONENTS C)
  if(NOT TARGET MPI::MPI_C)
    add_library(MPI::MPI_C INTERFACE IMPORTED)
  endif()
endif()
find_package(VTK 9.1 REQUIRED COMPONENTS RenderingOpenGL2 RenderingCore RenderingFreeType
  RenderingAnnotation RenderingContextOpenGL2 RenderingContext2D FiltersSources FiltersCore
  FiltersGeneral IOImage IOXML CommonCore CommonDataModel InteractionStyle ChartsCore
  ViewsContext2D)
find_library(OSMESA_LIBRARY OSMesa REQUIRED)
file(GLOB_RECURSE RENDER_SOURCES CONFIGURE_DEPENDS render/*.cpp)
add_library(hopper_render STATIC ${RENDER_SOURCES})
hopper_target(hopper_render)
target_link_libraries(hopper_render PUBLIC hopper_io PRIVATE ${OSMESA_LIBRARY} ${VTK_LIBRARIES})
vtk_module_autoinit(TARGETS hopper_render MODULES ${VTK_LIBRARIES})
# The GLX look-up functions defined in render/ must be seen by the GLEW library VTK loads.
target_link_options(hopper_render INTERFACE -rdynamic)
# bench/render.sh: the time of each image kind on the paper's hopper.
add_executable(hopper_render_bench bench/render_bench.cpp)
hopper_target(hopper_render_bench)
target_link_libraries(hopper_render_bench PRIVATE hopper_render hopper_io)

# run/: one run of a scene (stages, the outputs and their schedule, the render thread), and
# the averaging replay. What app/ and server/ both use.
file(GLOB_RECURSE RUN_SOURCES CONFIGURE_DEPENDS run/*.cpp)
add_library(hopper_run STATIC ${RUN_SOURCES})
hopper_target(hopper_run)
target_link_libraries(hopper_run PUBLIC hopper_render hopper_io hopper_analysis)

# app/: the command line (run, validate, bench, average, serve).
file(GLOB APP_LIB_SOURCES CONFIGURE_DEPENDS app/*.cpp)
list(FILTER APP_LIB_SOURCES EXCLUDE REGEX ".*/main\\.cpp$")
add_library(hopper_app STATIC ${APP_LIB_SOURCES})
hopper_target(hopper_app)
target_link_libraries(hopper_app PUBLIC hopper_run)

# server/: the HTTP service (`hopper serve`), the only place HTTP appears. Debian's cpp-httplib is
# a compiled library; its header must see the feature macros it was built with (pkg-config's
# Cflags), so it comes through pkg-config.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
file(GLOB SERVER_SOURCES CONFIGURE_DEPENDS server/*.cpp)
add_library(hopper_server STATIC ${SERVER_SOURCES})
hopper_target(hopper_server)
target_link_libraries(hopper_server PUBLIC hopper_run PRIVATE PkgConfig::HTTPLIB)

add_executable(hopper app/main.cpp)
hopper_target(hopper)
target_link_libraries(hopper PRIVATE hopper_app hopper_server)
target_compile_definitions(hopper PRIVATE HOPPER_WEB_DIR="${CMAKE_SOURCE_DIR}/web_static")
target_compile_definitions(hopper PRIVATE HOPPER_SCENES_DIR="${CMAKE_SOURCE_DIR}/scenes")

# bench/server_load.sh: the service's latency and a run's speed under a polling load.
add_executable(hopper_server_load bench/server_load.cpp)
hopper_target(hopper_server_load)
target_link_libraries(hopper_server_load PRIVATE hopper_server PkgConfig::HTTPLIB)
target_compile_definitions(hopper_server_load PRIVATE
  HOPPER_SCENES_DIR="${CMAKE_SOURCE_DIR}/scenes")

enable_testing()
add_subdirectory(tests)
if(HOPPER_FUZZ)
  add_subdirectory(fuzz)
endif()
