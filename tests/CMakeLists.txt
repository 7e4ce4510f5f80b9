# Integration tests: real sockets on 127.0.0.1, the server started by the test (in-process on
# an ephemeral port, or citypose-server as a subprocess). Unit tests live beside the code.

add_library(citypose_test_http STATIC ${CMAKE_CURRENT_SOURCE_DIR}/integration/http_client.cc)
target_include_directories(citypose_test_http PUBLIC ${PROJECT_SOURCE_DIR})
citypose_set_warnings(citypose_test_http)

add_executable(integration_server_test ${CMAKE_CURRENT_SOURCE_DIR}/integration/server_test.cc)
target_link_libraries(integration_server_test PRIVATE citypose_test_http citypose_http
                      citypose_server_backend citypose_proto_pb opencv_imgcodecs opencv_imgproc
                      GTest::gtest GTest::gtest_main GTest::gmock)
target_compile_definitions(integration_server_test PRIVATE CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
citypose_set_warnings(integration_server_test)
gtest_discover_tests(integration_server_test TEST_PREFIX "integration/server_test."
                     DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)

add_executable(integration_server_process_test
               ${CMAKE_CURRENT_SOURCE_DIR}/integration/server_process_test.cc)
target_link_libraries(integration_server_process_test PRIVATE citypose_test_http citypose_proto
                      citypose_proto_pb opencv_imgcodecs opencv_imgproc
                      GTest::gtest GTest::gtest_main GTest::gmock)
target_compile_definitions(integration_server_process_test PRIVATE
  CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  CITYPOSE_SERVER_BINARY="$<TARGET_FILE:citypose-server>"
  CITYPOSE_CLIENT_BINARY="$<TARGET_FILE:citypose-client>")
add_dependencies(integration_server_process_test citypose-server citypose-client)
citypose_set_warnings(integration_server_process_test)
gtest_discover_tests(integration_server_process_test TEST_PREFIX "integration/server_process_test."
                     DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 180)

# citypose-loadgen: the bounded load run of tests/load/run_load.sh (not a ctest: it needs a
# running server and minutes of CPU).
add_executable(citypose-loadgen ${CMAKE_CURRENT_SOURCE_DIR}/load/localize_load.cc)
target_link_libraries(citypose-loadgen PRIVATE citypose_test_http nlohmann_json::nlohmann_json
                                               opencv_imgcodecs opencv_imgproc
                                               Threads::Threads)
citypose_set_warnings(citypose-loadgen)
