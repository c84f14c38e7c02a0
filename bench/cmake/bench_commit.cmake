# Run at every build (cmake -P): writes OUT with the commit the sources are at and the tracked files
# that differ from it, rewriting the file only when that changes (so nothing recompiles otherwise).
execute_process(COMMAND git rev-parse --short HEAD WORKING_DIRECTORY ${SRC}
  OUTPUT_VARIABLE commit OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
execute_process(COMMAND git status --porcelain --untracked-files=no WORKING_DIRECTORY ${SRC}
  OUTPUT_VARIABLE status OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT commit)
  set(commit unknown)
endif()
# Porcelain v1 lines are "XY PATH": the path starts at column 3.
set(dirty "")
string(REPLACE "\n" ";" lines "${status}")
foreach(line IN LISTS lines)
  string(SUBSTRING "${line}" 3 -1 path)
  string(REPLACE "\"" "" path "${path}")
  string(APPEND dirty " ${path}")
endforeach()
string(STRIP "${dirty}" dirty)
set(text "#define IVM_BENCH_BUILD_COMMIT \"${commit}\"\n#define IVM_BENCH_BUILD_DIRTY \"${dirty}\"\n")
if(EXISTS ${OUT})
  file(READ ${OUT} old)
endif()
if(NOT "${old}" STREQUAL "${text}")
  file(WRITE ${OUT} "${text}")
endif()
