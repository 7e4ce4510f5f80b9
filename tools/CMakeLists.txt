# Command-line tools: map build, demo city, (later) scene synthesis, evaluation, training.
function(citypose_add_tool name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN} Boost::program_options)
  citypose_set_warnings(${name})
endfunction()

citypose_add_tool(citypose-make-demo-city make_demo_city.cc citypose_geo)
citypose_add_tool(citypose-synth synth_main.cc citypose_synth nlohmann_json::nlohmann_json)
citypose_add_tool(citypose-mapbuild mapbuild_main.cc citypose_mapio)

if(CITYPOSE_BUILD_TESTS)
  # The shipped demo city is exactly what the generator makes (so it can be regenerated).
  add_test(NAME tools/make_demo_city_reproduces_shipped_map
           COMMAND ${CMAKE_COMMAND} -DGENERATOR=$<TARGET_FILE:citypose-make-demo-city>
                   -DSHIPPED=${PROJECT_SOURCE_DIR}/data/demo-city.osm
                   -DOUT=${CMAKE_CURRENT_BINARY_DIR}/demo-city-regenerated.osm
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/compare_demo_city.cmake)
  # The README's map build works on the shipped map and verifies every tile.
  add_test(NAME tools/mapbuild_demo_city
           COMMAND citypose-mapbuild ${PROJECT_SOURCE_DIR}/data/demo-city.osm
                   ${CMAKE_CURRENT_BINARY_DIR}/demo-city.citypack --verify --quiet)
  set_tests_properties(tools/mapbuild_demo_city PROPERTIES
                       PASS_REGULAR_EXPRESSION "buildings +355\n")
  # Bad input: a clear error and a non-zero exit, no crash.
  add_test(NAME tools/mapbuild_missing_input
           COMMAND citypose-mapbuild ${CMAKE_CURRENT_BINARY_DIR}/no-such-file.osm
                   ${CMAKE_CURRENT_BINARY_DIR}/never-written.citypack --quiet)
  set_tests_properties(tools/mapbuild_missing_input PROPERTIES
                       PASS_REGULAR_EXPRESSION "cannot import .*no-such-file.osm")
endif()

# Segmentation (issue 5): training from LabelMeFacade, and labelling one photo.
citypose_add_tool(citypose-train-seg train_seg_main.cc citypose_vision)
citypose_add_tool(citypose-segment segment_main.cc citypose_vision opencv_imgcodecs)
target_compile_definitions(citypose-segment PRIVATE CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(CITYPOSE_BUILD_TESTS)
  # A missing segmenter model is a clear start-up error, not a crash.
  add_test(NAME tools/segment_missing_model
           COMMAND citypose-segment ${CMAKE_CURRENT_BINARY_DIR}/no-photo.jpg
                   --out ${CMAKE_CURRENT_BINARY_DIR}/never-written.png
                   --model ${CMAKE_CURRENT_BINARY_DIR}/no-such-model.yml.gz)
  set_tests_properties(tools/segment_missing_model PROPERTIES
                       PASS_REGULAR_EXPRESSION "NOT_FOUND: segmenter model .*no-such-model.yml.gz does not exist")
endif()

# Evaluation (issue 3): citypose-eval and its tests.
add_subdirectory(eval)

# citypose-localize (issues 4 and 6): one request answered by the server's own backend, codec
# and decoder, without HTTP. Linking citypose_server_backend (not copying it) keeps the CLI's
# answer the server's answer.
citypose_add_tool(citypose-localize localize_main.cc citypose_server_backend citypose_synth
                  nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc)
# --facade-model auto also finds the repository's classifier when run from a build directory.
target_compile_definitions(citypose-localize PRIVATE CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(CITYPOSE_BUILD_TESTS)
  # The wire contract's example request against the shipped demo city: a 200-style answer
  # (the 8x6 photo has no lines, so the status says the sensor pose was kept).
  add_test(NAME tools/localize_example_request
           COMMAND citypose-localize --map ${PROJECT_SOURCE_DIR}/data/demo-city.osm
                   --request ${PROJECT_SOURCE_DIR}/proto/examples/localize_request.json)
  set_tests_properties(tools/localize_example_request PROPERTIES
                       PASS_REGULAR_EXPRESSION "\"quality\":{.*\"horizontalAccuracyM\":[0-9.]+.*\"status\":\"[A-Z_]+\"")
  # Outside the map: the server's FAILED_PRECONDITION body, saying where coverage is.
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/localize_outside_coverage.json
       "{\"intrinsics\": {\"horizontalFovDeg\": 63.0},\n"
       " \"sensor\": {\"latitude\": 48.8566, \"longitude\": 2.3522,\n"
       "            \"orientation\": {\"headingDeg\": 130, \"pitchDeg\": 5, \"rollDeg\": -1}}}\n")
  add_test(NAME tools/localize_outside_coverage
           COMMAND citypose-localize --map ${PROJECT_SOURCE_DIR}/data/demo-city.osm
                   --request ${CMAKE_CURRENT_BINARY_DIR}/localize_outside_coverage.json
                   --image ${PROJECT_SOURCE_DIR}/proto/examples/photo.png)
  set_tests_properties(tools/localize_outside_coverage PROPERTIES
                       PASS_REGULAR_EXPRESSION "\"status\":\"FAILED_PRECONDITION\"")
endif()
