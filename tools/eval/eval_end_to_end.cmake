# citypose-synth -> citypose-eval on the demo city; checks the outputs, not the accuracy (that is
# what the printed table is for).
file(REMOVE_RECURSE ${WORK})
execute_process(COMMAND ${SYNTH} --map ${MAP} --count 3 --seed 11 --out ${WORK}/scenes
                RESULT_VARIABLE rc ERROR_VARIABLE synth_err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "citypose-synth failed (${rc}): ${synth_err}")
endif()
# A scene another tool got wrong: the run must report it and go on.
file(WRITE ${WORK}/scenes/broken.json "{\"request\": {")
execute_process(COMMAND ${EVAL} --map ${MAP} --scenes ${WORK}/scenes --out ${WORK}/out --worst 2
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message("${out}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "citypose-eval failed (${rc}): ${err}")
endif()
foreach(needle "4 scenes, 3 evaluated, 1 bad" "rotation < 1 deg" "position < 4 m" "84.4 %"
               "worse than sensor" "median ms")
  string(FIND "${out}" "${needle}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "table lacks '${needle}'")
  endif()
endforeach()
string(FIND "${err}" "broken" at)
if(at EQUAL -1)
  message(FATAL_ERROR "the broken scene was not reported: ${err}")
endif()
# Count newlines rather than file(STRINGS): messages hold ';', CMake's list separator.
file(READ ${WORK}/out/eval.csv csv)
string(REGEX MATCHALL "\n" newlines "${csv}")
list(LENGTH newlines n)
if(NOT n EQUAL 5)
  message(FATAL_ERROR "eval.csv has ${n} lines, expected a header and 4 rows")
endif()
string(FIND "${csv}" "\nbroken,BAD_SCENE," at)
if(at EQUAL -1)
  message(FATAL_ERROR "eval.csv lacks the broken scene's row")
endif()
file(GLOB triptychs ${WORK}/out/worst_*.png)
list(LENGTH triptychs nt)
if(NOT EXISTS ${WORK}/out/ranked_errors.png OR NOT nt EQUAL 2)
  message(FATAL_ERROR "expected ranked_errors.png and 2 triptychs, found ${nt}")
endif()
# The label images as the translation stage's p(facade) (the oracle segmenter).
execute_process(COMMAND ${EVAL} --map ${MAP} --scenes ${WORK}/scenes --out ${WORK}/out-labels
                        --worst 1 --facade labels
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
string(FIND "${out}" "p(facade): label images" at)
if(NOT rc EQUAL 0 OR at EQUAL -1)
  message(FATAL_ERROR "--facade labels failed (${rc}): ${out} ${err}")
endif()
# The repository's patch classifier inside Localize, as a configured server runs it.
execute_process(COMMAND ${EVAL} --map ${MAP} --scenes ${WORK}/scenes --worst 0 --facade patch
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
string(FIND "${out}" "p(facade): patch classifier" at)
if(NOT rc EQUAL 0 OR at EQUAL -1)
  message(FATAL_ERROR "--facade patch failed (${rc}): ${out} ${err}")
endif()
# Usage errors are exit code 2, a directory without any usable scene is 1.
execute_process(COMMAND ${EVAL} --map ${MAP} --scenes ${WORK}/scenes --facade magic
                RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
if(NOT rc EQUAL 2)
  message(FATAL_ERROR "--facade magic should exit 2, got ${rc}")
endif()
execute_process(COMMAND ${EVAL} --scenes ${WORK}/scenes RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
if(NOT rc EQUAL 2)
  message(FATAL_ERROR "missing --map should exit 2, got ${rc}")
endif()
file(MAKE_DIRECTORY ${WORK}/only_broken)
file(WRITE ${WORK}/only_broken/x.json "[]")
execute_process(COMMAND ${EVAL} --map ${MAP} --scenes ${WORK}/only_broken RESULT_VARIABLE rc
                OUTPUT_QUIET ERROR_QUIET)
if(NOT rc EQUAL 1)
  message(FATAL_ERROR "no evaluable scene should exit 1, got ${rc}")
endif()
