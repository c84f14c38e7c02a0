# cmake -DGLSLC=glslc -DSHADER=record_pairs.comp -DINCLUDES="dir|dir" -DOUT=x.spvasm -P CheckNoContraction.cmake
# Every float add, subtract and multiply of the shader must carry SPIR-V's NoContraction decoration
# (GLSL `precise`): a driver may otherwise fuse a*b+c into one FMA, and the GPU's triangle test would
# no longer give the CPU's bits. lavapipe never fuses, so the agreement tests cannot see a lost
# `precise`; this check can, on any machine. Run on record_pairs.comp, whose only float arithmetic is
# the triangle test.
cmake_minimum_required(VERSION 3.25)  # IN_LIST in script mode
set(include_flags "")
string(REPLACE "|" ";" include_dirs "${INCLUDES}")
foreach(dir IN LISTS include_dirs)
  list(APPEND include_flags -I${dir})
endforeach()
execute_process(COMMAND ${GLSLC} --target-env=vulkan1.1 -O ${include_flags} -S ${SHADER} -o ${OUT}
                RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "glslc failed on ${SHADER}: ${err}")
endif()
file(STRINGS ${OUT} lines)
set(decorated "")
set(arithmetic "")
foreach(line IN LISTS lines)
  if(line MATCHES "OpDecorate (%[A-Za-z0-9_]+) NoContraction")
    list(APPEND decorated ${CMAKE_MATCH_1})
  elseif(line MATCHES "(%[A-Za-z0-9_]+) = (OpFMul|OpFAdd|OpFSub|OpVectorTimesScalar|OpDot) ")
    list(APPEND arithmetic "${CMAKE_MATCH_1}:${CMAKE_MATCH_2}")
  endif()
endforeach()
list(LENGTH arithmetic total)
set(missing "")
foreach(entry IN LISTS arithmetic)
  string(REPLACE ":" ";" parts ${entry})
  list(GET parts 0 id)
  if(NOT id IN_LIST decorated)
    list(APPEND missing ${entry})
  endif()
endforeach()
if(missing)
  message(FATAL_ERROR "${SHADER}: float arithmetic without NoContraction (a lost `precise`?): ${missing}")
endif()
if(total LESS 20)
  message(FATAL_ERROR "${SHADER}: only ${total} float operations found; the check is not looking at the triangle test")
endif()
message(STATUS "${SHADER}: all ${total} float add/sub/mul operations are NoContraction")
