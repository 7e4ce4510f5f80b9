# citypose-server. Beast lives only in http_server.cc (25-35 s and ~1 GB to compile); everything
# else is plain C++ that builds and unit-tests in seconds.

execute_process(COMMAND git rev-parse --short=12 HEAD
                WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE CITYPOSE_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET)
if(NOT CITYPOSE_GIT_REVISION)
  set(CITYPOSE_GIT_REVISION "unknown")
endif()

# Routing, limits, codecs, worker pool, metrics, API keys: no Beast, no map implementation.
add_library(citypose_server_core STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/api_keys.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/metrics.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/multipart.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/service.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/worker_pool.cc)
target_include_directories(citypose_server_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(citypose_server_core PUBLIC citypose_proto citypose_map
                                                  nlohmann_json::nlohmann_json Threads::Threads)
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/metrics.cc PROPERTIES COMPILE_DEFINITIONS
  "CITYPOSE_VERSION=\"${PROJECT_VERSION}\";CITYPOSE_GIT_REVISION=\"${CITYPOSE_GIT_REVISION}\"")
citypose_set_warnings(citypose_server_core)

# The real backend: CityMap over the tile cache + the estimator.
add_library(citypose_server_backend STATIC ${CMAKE_CURRENT_SOURCE_DIR}/city_map_backend.cc)
target_link_libraries(citypose_server_backend PUBLIC citypose_server_core citypose_estimate
                                                     citypose_mapio)
citypose_set_warnings(citypose_server_backend)

# The Beast front end (one translation unit).
add_library(citypose_http STATIC ${CMAKE_CURRENT_SOURCE_DIR}/http_server.cc)
target_link_libraries(citypose_http PUBLIC citypose_server_core Boost::headers Threads::Threads)
citypose_set_warnings(citypose_http)
if(CITYPOSE_SANITIZE STREQUAL "thread")
  # Asio's fenced blocks use std::atomic_thread_fence, which TSan does not model (GCC 12 warns
  # -Wtsan, an error here). The scheduler's mutex already orders handler hand-offs, so the
  # fences are dropped in TSan builds only.
  target_compile_definitions(citypose_http PRIVATE BOOST_ASIO_DISABLE_FENCED_BLOCK)
endif()

add_executable(citypose-server ${CMAKE_CURRENT_SOURCE_DIR}/main.cc)
target_link_libraries(citypose-server PRIVATE citypose_http citypose_server_backend
                                              Boost::program_options)
citypose_set_warnings(citypose-server)
install(TARGETS citypose-server RUNTIME DESTINATION bin)

if(CITYPOSE_BUILD_TESTS)
  foreach(test_name api_keys_test metrics_test multipart_test worker_pool_test)
    add_executable(server_${test_name} ${CMAKE_CURRENT_SOURCE_DIR}/${test_name}.cc)
    target_link_libraries(server_${test_name} PRIVATE citypose_server_core
                                                      GTest::gtest GTest::gtest_main GTest::gmock)
    citypose_set_warnings(server_${test_name})
    gtest_discover_tests(server_${test_name} TEST_PREFIX "server/${test_name}." DISCOVERY_TIMEOUT 60)
  endforeach()
endif()
