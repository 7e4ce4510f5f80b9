# Speed and accuracy benchmarks: plain executables that print tables (see README.md).

# citypose-bench-map: neighbourhood query, ray casts, ENU conversion, cache bytes per building.
add_executable(citypose-bench-map ${CMAKE_CURRENT_SOURCE_DIR}/map_bench.cc)
target_link_libraries(citypose-bench-map PRIVATE citypose_map)
target_compile_definitions(citypose-bench-map PRIVATE CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
citypose_set_warnings(citypose-bench-map)
