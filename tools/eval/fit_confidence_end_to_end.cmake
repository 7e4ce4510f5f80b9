# citypose-fit-confidence on a CSV shaped like citypose-eval's: 40 scenes where the right answers
# (most likely position within 2 m) have the large margins. The fit must say so (a positive
# margin weight), print the gate table, and refuse a file without the counters.
file(MAKE_DIRECTORY ${WORK})
set(csv "scene,status,sensor_position_error_m,most_likely_position_error_m,marginPerColumn,")
string(APPEND csv "deficitPerColumn,edgeAgreement,offsetFromSensorM,yawCorrectionDeg,")
string(APPEND csv "gainOverSensorPerColumn,sensorAccuracyM,message\n")
foreach(i RANGE 39)
  math(EXPR odd "${i} % 2")
  math(EXPR jitter "${i} % 7")
  if(odd)
    set(err "0.${jitter}")
    math(EXPR margin "20 + ${jitter} * 5")
  else()
    math(EXPR err "6 + ${jitter}")
    set(margin "0.${jitter}")
  endif()
  # Every seventh scene contradicts the rule, so the data are not separable.
  if(jitter EQUAL 3)
    set(margin "3")
  endif()
  string(APPEND csv "s${i},ORIENTATION_ONLY,7.5,${err},${margin},10,0.2,5,0.3,4,10,\"a, b\"\n")
endforeach()
file(WRITE ${WORK}/eval.csv "${csv}")
execute_process(COMMAND ${FIT} --csv ${WORK}/eval.csv RESULT_VARIABLE rc OUTPUT_VARIABLE out
                ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "citypose-fit-confidence failed (${rc}): ${out}${err}")
endif()
if(NOT out MATCHES "40 scenes, most likely position within 2.0 m in 20")
  message(FATAL_ERROR "wrong scene count:\n${out}")
endif()
if(NOT out MATCHES "log1p\\(margin\\) +\\+[0-9]")
  message(FATAL_ERROR "the margin weight should be positive:\n${out}")
endif()
if(NOT out MATCHES "\\| 0.7 \\| [0-9]+ \\|" OR NOT out MATCHES "--weights=")
  message(FATAL_ERROR "no gate table or weights line:\n${out}")
endif()
# The contradicting scenes localize at the lowest gate 1.5 m worse than the sensor (9 m against
# 7.5 m): counted by any amount, and by more than a margin only when the margin is under 1.5 m.
execute_process(COMMAND ${FIT} --csv ${WORK}/eval.csv --worse-margin-m 2 RESULT_VARIABLE rc
                OUTPUT_VARIABLE out ERROR_VARIABLE err)
set(gate_03 "\\| 0.3 \\| [0-9]+ \\| [^|]+\\| [^|]+\\| [^|]+\\|")
if(NOT rc EQUAL 0 OR NOT out MATCHES "\\| by > 2 m \\|"
   OR NOT out MATCHES "${gate_03} 7.5 % \\| 0.0 % \\|")
  message(FATAL_ERROR "at gate 0.3, worse by any amount 7.5 %, by more than 2 m 0.0 %:\n${out}")
endif()
execute_process(COMMAND ${FIT} --csv ${WORK}/eval.csv --worse-margin-m 1 RESULT_VARIABLE rc
                OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0 OR NOT out MATCHES "${gate_03} 7.5 % \\| 7.5 % \\|")
  message(FATAL_ERROR "worse by more than 1 m should be 7.5 % at gate 0.3:\n${out}${err}")
endif()
execute_process(COMMAND ${FIT} --csv ${WORK}/eval.csv --worse-margin-m -1 RESULT_VARIABLE rc
                OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 2 OR NOT err MATCHES "--worse-margin-m must be >= 0")
  message(FATAL_ERROR "a negative margin is a usage error (${rc}): ${out}${err}")
endif()

file(WRITE ${WORK}/bad.csv "scene,status,position_error_m\ns0,LOCALIZED,1.0\n")
execute_process(COMMAND ${FIT} --csv ${WORK}/bad.csv RESULT_VARIABLE rc OUTPUT_VARIABLE out
                ERROR_VARIABLE err)
if(rc EQUAL 0 OR NOT err MATCHES "has no column")
  message(FATAL_ERROR "a CSV without the counters must be refused (${rc}): ${out}${err}")
endif()
