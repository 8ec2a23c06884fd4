# libFuzzer targets (scripts/fuzz.sh): the scene parser and the HTTP layer.
add_executable(fuzz_scene fuzz_scene.cpp)
hopper_target(fuzz_scene)
target_link_libraries(fuzz_scene PRIVATE hopper_io)
target_link_options(fuzz_scene PRIVATE -fsanitize=fuzzer)

add_executable(fuzz_http fuzz_http.cpp)
hopper_target(fuzz_http)
target_link_libraries(fuzz_http PRIVATE hopper_server)
target_link_options(fuzz_http PRIVATE -fsanitize=fuzzer)
target_compile_definitions(fuzz_http PRIVATE HOPPER_WEB_DIR="${CMAKE_SOURCE_DIR}/web_static"
                                             HOPPER_SCENES_DIR="${CMAKE_SOURCE_DIR}/scenes")
