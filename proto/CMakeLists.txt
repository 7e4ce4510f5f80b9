# proto: see README.md

# --- citypose_proto (service engineer): the wire contract and its one JSON codec -------------
# Generated C++ for localize.proto. Only tests (and any client that wants typed messages) use
# it: the codec itself is nlohmann-json, and the test proves both agree. Built without
# citypose_set_warnings because protoc's output is not ours to fix; consumers see it as SYSTEM.
add_library(citypose_proto_pb STATIC ${CMAKE_CURRENT_SOURCE_DIR}/citypose/v1/localize.proto)
protobuf_generate(TARGET citypose_proto_pb LANGUAGE cpp
                  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_include_directories(citypose_proto_pb SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(citypose_proto_pb PUBLIC protobuf::libprotobuf)

add_library(citypose_proto STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/api_error.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/localize_codec.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/image_decode.cc)
target_include_directories(citypose_proto PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(citypose_proto PUBLIC citypose_estimate citypose_geo nlohmann_json::nlohmann_json
                                            opencv_core opencv_imgcodecs)
citypose_set_warnings(citypose_proto)

if(CITYPOSE_BUILD_TESTS)
  foreach(test_name localize_codec_test image_decode_test localize_proto_test)
    add_executable(proto_${test_name} ${CMAKE_CURRENT_SOURCE_DIR}/${test_name}.cc)
    target_link_libraries(proto_${test_name} PRIVATE citypose_proto citypose_proto_pb
                                                     GTest::gtest GTest::gtest_main GTest::gmock)
    target_compile_definitions(proto_${test_name} PRIVATE
      CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    citypose_set_warnings(proto_${test_name})
    gtest_discover_tests(proto_${test_name} TEST_PREFIX "proto/${test_name}." DISCOVERY_TIMEOUT 60)
  endforeach()
endif()
# --- end citypose_proto ----------------------------------------------------------------------

# --- citypose_mapio (map import engineer): GeoJSON buildings and the format-picking map loader -
# Lives outside core because core knows no JSON; OSM import itself is core/map/osm_import.
add_library(citypose_mapio STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/geojson_buildings.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/map_file.cc)
target_include_directories(citypose_mapio PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(citypose_mapio PUBLIC citypose_map nlohmann_json::nlohmann_json)
citypose_set_warnings(citypose_mapio)

if(CITYPOSE_BUILD_TESTS)
  add_executable(proto_geojson_buildings_test ${CMAKE_CURRENT_SOURCE_DIR}/geojson_buildings_test.cc)
  target_link_libraries(proto_geojson_buildings_test PRIVATE citypose_mapio
                                                            GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(proto_geojson_buildings_test PRIVATE
    CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CITYPOSE_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  citypose_set_warnings(proto_geojson_buildings_test)
  gtest_discover_tests(proto_geojson_buildings_test TEST_PREFIX "proto/geojson_buildings_test."
                       DISCOVERY_TIMEOUT 60)
endif()
# --- end citypose_mapio ----------------------------------------------------------------------
