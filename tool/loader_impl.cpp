// The one translation unit that compiles the loader's implementation for the tool, the tracer and
// the tests.
#define IVM_LOADER_IMPLEMENTATION
#include "ivm.h"
