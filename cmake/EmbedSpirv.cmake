# cmake -DIN=kernel.spv -DOUT=kernel_spv.h -DNAME=kKernelSpirv -P EmbedSpirv.cmake
# Writes the SPIR-V words of IN as a C++ array, so that an installed `ivm` carries its kernels.
file(READ ${IN} hex HEX)
string(LENGTH "${hex}" length)
math(EXPR remainder "${length} % 8")
if(length EQUAL 0 OR NOT remainder EQUAL 0)
  message(FATAL_ERROR "${IN} is not a whole number of 32-bit SPIR-V words")
endif()
# Little-endian bytes aabbccdd -> word 0xddccbbaa.
string(REGEX REPLACE "([0-9a-f][0-9a-f])([0-9a-f][0-9a-f])([0-9a-f][0-9a-f])([0-9a-f][0-9a-f])" "0x\\4\\3\\2\\1u," words "${hex}")
string(REGEX REPLACE "(0x[0-9a-f]+u,0x[0-9a-f]+u,0x[0-9a-f]+u,0x[0-9a-f]+u,0x[0-9a-f]+u,0x[0-9a-f]+u,0x[0-9a-f]+u,0x[0-9a-f]+u,)" "\\1\n    " words "${words}")
get_filename_component(source ${IN} NAME)
file(WRITE ${OUT}.tmp "// Generated from ${source} by cmake/EmbedSpirv.cmake; do not edit.\n#pragma once\n#include <cstdint>\n\ninline constexpr uint32_t ${NAME}[] = {\n    ${words}\n};\n")
file(RENAME ${OUT}.tmp ${OUT})
