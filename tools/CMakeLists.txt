# Command-line tools: map build, demo city, (later) scene synthesis, evaluation, training.
function(citypose_add_tool name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN} Boost::program_options)
  citypose_set_warnings(${name})
endfunction()

citypose_add_tool(citypose-make-demo-city make_demo_city.cc citypose_geo)
citypose_add_tool(citypose-synth synth_main.cc citypose_synth nlohmann_json::nlohmann_json)
citypose_add_tool(citypose-mapbuild mapbuild_main.cc citypose_mapio)
