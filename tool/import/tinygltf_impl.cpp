// The implementation of tinygltf 2.7 (Debian's header), in namespace ivm_tinygltf: see
// tinygltf_private.h for why ivm does not call Debian's libtinygltf.so.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wall"
#pragma GCC diagnostic ignored "-Wextra"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#define TINYGLTF_IMPLEMENTATION
#include "import/tinygltf_private.h"
#pragma GCC diagnostic pop
