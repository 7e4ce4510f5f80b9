# Speed and accuracy benchmarks: plain executables that print tables (see README.md).

# citypose-bench-map: neighbourhood query, ray casts, ENU conversion, cache bytes per building.
add_executable(citypose-bench-map ${CMAKE_CURRENT_SOURCE_DIR}/map_bench.cc)
target_link_libraries(citypose-bench-map PRIVATE citypose_map)
target_compile_definitions(citypose-bench-map PRIVATE CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
citypose_set_warnings(citypose-bench-map)

# citypose-eval-orientation: the orientation stage (paper §3.1) on the York Urban DB (issue 4):
# vertical and rotation errors, LSD vs FLD, per-substage timings. Reads ../shared/data/yud.
add_executable(citypose-eval-orientation ${CMAKE_CURRENT_SOURCE_DIR}/orientation_eval.cc)
target_link_libraries(citypose-eval-orientation PRIVATE citypose_estimate opencv_imgcodecs)
target_compile_definitions(citypose-eval-orientation PRIVATE
  CITYPOSE_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
citypose_set_warnings(citypose-eval-orientation)

# citypose-eval-translation: the translation stage (issue 6) on citypose-synth scenes (label-derived
# p(façade)): position error vs the sensor, confidence calibration, per-stage timings.
add_executable(citypose-eval-translation ${CMAKE_CURRENT_SOURCE_DIR}/translation_eval.cc)
target_link_libraries(citypose-eval-translation PRIVATE citypose_estimate opencv_imgcodecs
                      nlohmann_json::nlohmann_json)
citypose_set_warnings(citypose-eval-translation)

# citypose-eval-seg: segmenters on the LabelMeFacade val split (IoU, accuracy, time, calibration).
add_executable(citypose-eval-seg ${CMAKE_CURRENT_SOURCE_DIR}/seg_eval.cc)
target_link_libraries(citypose-eval-seg PRIVATE citypose_estimate citypose_vision
                      Boost::program_options)
target_compile_definitions(citypose-eval-seg PRIVATE CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
citypose_set_warnings(citypose-eval-seg)
