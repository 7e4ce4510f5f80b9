# The library, layered bottom to top; each module depends only on the ones above it here.
citypose_add_module(citypose_base ${CMAKE_CURRENT_SOURCE_DIR}/base DEPS Threads::Threads)
citypose_add_module(citypose_geo ${CMAKE_CURRENT_SOURCE_DIR}/geo DEPS citypose_base Eigen3::Eigen citypose_geographiclib)
citypose_add_module(citypose_map ${CMAKE_CURRENT_SOURCE_DIR}/map DEPS citypose_geo citypose_osmium ZLIB::ZLIB)
citypose_add_module(citypose_vision ${CMAKE_CURRENT_SOURCE_DIR}/vision
                    DEPS citypose_geo opencv_core opencv_imgproc opencv_ximgproc opencv_imgcodecs
                         opencv_ml opencv_dnn)
citypose_add_module(citypose_estimate ${CMAKE_CURRENT_SOURCE_DIR}/estimate
                    DEPS citypose_map citypose_vision opencv_core opencv_imgproc)
citypose_add_module(citypose_synth ${CMAKE_CURRENT_SOURCE_DIR}/synth DEPS citypose_map opencv_core opencv_imgproc opencv_imgcodecs)
# The York Urban orientation test decodes JPEGs; the library itself links no codecs.
if(TARGET estimate_orientation_yud_test)
  target_link_libraries(estimate_orientation_yud_test PRIVATE opencv_imgcodecs)
endif()
# The translation tests render their scenes with the synthesis renderer.
if(TARGET estimate_translation_test)
  target_link_libraries(estimate_translation_test PRIVATE citypose_synth)
endif()
