# client: citypose-client, which sends a phone photo to the server with the sensor pose its
# metadata holds. Depends on core/ (geometry) and the codec in proto/ (the request it builds is
# checked by the server's own parser before it is sent); nothing depends on it.

find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBEXIF REQUIRED IMPORTED_TARGET libexif)

# Everything but the HTTP transport: EXIF reading, the request builder, the answer overlay.
add_library(citypose_client STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/answer_overlay.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/photo_metadata.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/sensor_from_photo.cc)
target_include_directories(citypose_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(citypose_client PUBLIC citypose_proto citypose_mapio citypose_synth
                                             citypose_geo PkgConfig::LIBEXIF
                                             nlohmann_json::nlohmann_json)
citypose_set_warnings(citypose_client)

# The Beast transport (one translation unit: Beast is slow to compile).
add_library(citypose_client_http STATIC ${CMAKE_CURRENT_SOURCE_DIR}/localize_client.cc)
target_include_directories(citypose_client_http PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(citypose_client_http PUBLIC citypose_base Boost::headers Threads::Threads)
citypose_set_warnings(citypose_client_http)

add_executable(citypose-client ${CMAKE_CURRENT_SOURCE_DIR}/client_main.cc)
target_link_libraries(citypose-client PRIVATE citypose_client citypose_client_http
                                              Boost::program_options opencv_imgcodecs
                                              opencv_imgproc)
citypose_set_warnings(citypose-client)

if(CITYPOSE_BUILD_TESTS)
  foreach(test_name answer_overlay_test photo_metadata_test sensor_from_photo_test
                    localize_client_test)
    add_executable(client_${test_name} ${CMAKE_CURRENT_SOURCE_DIR}/${test_name}.cc)
    target_link_libraries(client_${test_name} PRIVATE citypose_client citypose_client_http
                          GTest::gtest GTest::gtest_main GTest::gmock)
    target_include_directories(client_${test_name} PRIVATE ${PROJECT_BINARY_DIR})
    target_compile_definitions(client_${test_name} PRIVATE
      CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      CITYPOSE_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
    citypose_set_warnings(client_${test_name})
    gtest_discover_tests(client_${test_name} TEST_PREFIX "client/${test_name}."
                         DISCOVERY_TIMEOUT 60)
  endforeach()
  # The gravity test checks the request against the photo's own vertical lines (core's
  # orientation stage); the multipart test parses the body with the server's parser.
  target_link_libraries(client_sensor_from_photo_test PRIVATE citypose_estimate citypose_vision
                                                              opencv_imgcodecs opencv_imgproc)
  target_link_libraries(client_localize_client_test PRIVATE citypose_server_core)
endif()
