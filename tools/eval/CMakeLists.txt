# citypose-eval (issue 3): the estimator's accuracy on DESIGN.md §4 scenes, in the paper's terms.
add_library(citypose_eval STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/eval_metrics.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/scene_loader.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/eval_plots.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/csv_table.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/logistic_regression.cc)
target_include_directories(citypose_eval PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(citypose_eval PUBLIC citypose_proto citypose_mapio citypose_synth
                                           opencv_core opencv_imgproc opencv_imgcodecs
                                           nlohmann_json::nlohmann_json)
citypose_set_warnings(citypose_eval)

add_executable(citypose-eval ${CMAKE_CURRENT_SOURCE_DIR}/../eval_main.cc)
target_link_libraries(citypose-eval PRIVATE citypose_eval citypose_estimate Boost::program_options
                                            Threads::Threads)
citypose_set_warnings(citypose-eval)
# --facade patch finds the repository's segmenter model by default.
target_compile_definitions(citypose-eval PRIVATE CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Next to the other tools (build/tools/citypose-eval), where the README's commands look.
set_target_properties(citypose-eval PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/..)

# citypose-fit-confidence (issue 6): the translation confidence fitted to citypose-eval runs.
add_executable(citypose-fit-confidence ${CMAKE_CURRENT_SOURCE_DIR}/../fit_confidence_main.cc)
target_link_libraries(citypose-fit-confidence PRIVATE citypose_eval citypose_estimate
                                                      Boost::program_options)
citypose_set_warnings(citypose-fit-confidence)
set_target_properties(citypose-fit-confidence PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                                         ${CMAKE_CURRENT_BINARY_DIR}/..)

if(CITYPOSE_BUILD_TESTS)
  foreach(test csv_table logistic_regression)
    add_executable(tools_${test}_test ${CMAKE_CURRENT_SOURCE_DIR}/${test}_test.cc)
    target_link_libraries(tools_${test}_test PRIVATE citypose_eval GTest::gtest GTest::gtest_main)
    citypose_set_warnings(tools_${test}_test)
    gtest_discover_tests(tools_${test}_test TEST_PREFIX "tools/${test}_test."
                         DISCOVERY_TIMEOUT 60)
  endforeach()
  add_executable(tools_eval_metrics_test ${CMAKE_CURRENT_SOURCE_DIR}/eval_metrics_test.cc)
  target_link_libraries(tools_eval_metrics_test PRIVATE citypose_eval GTest::gtest
                                                        GTest::gtest_main)
  citypose_set_warnings(tools_eval_metrics_test)
  gtest_discover_tests(tools_eval_metrics_test TEST_PREFIX "tools/eval_metrics_test."
                       DISCOVERY_TIMEOUT 60)
  # End to end: three scenes synthesised from the shipped demo city plus one broken scene; the
  # run must go on past the broken one, print the table and write the CSV and the PNGs.
  add_test(NAME tools/eval_end_to_end
           COMMAND ${CMAKE_COMMAND} -DSYNTH=$<TARGET_FILE:citypose-synth>
                   -DEVAL=$<TARGET_FILE:citypose-eval>
                   -DMAP=${PROJECT_SOURCE_DIR}/data/demo-city.osm
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/eval_end_to_end
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/eval_end_to_end.cmake)
  set_tests_properties(tools/eval_end_to_end PROPERTIES TIMEOUT 600)
  add_test(NAME tools/fit_confidence_end_to_end
           COMMAND ${CMAKE_COMMAND} -DFIT=$<TARGET_FILE:citypose-fit-confidence>
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/fit_confidence_end_to_end
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/fit_confidence_end_to_end.cmake)
endif()
