# Regenerates the demo city and fails when it differs from the shipped data/demo-city.osm.
execute_process(COMMAND ${GENERATOR} --out ${OUT} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "citypose-make-demo-city failed (${rc})")
endif()
file(SHA256 ${SHIPPED} shipped_hash)
file(SHA256 ${OUT} regenerated_hash)
if(NOT shipped_hash STREQUAL regenerated_hash)
  message(FATAL_ERROR "data/demo-city.osm differs from the generator's output: regenerate it with "
                      "citypose-make-demo-city --out data/demo-city.osm")
endif()
