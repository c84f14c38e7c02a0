/* The header with its implementation, the way exactly one translation unit of a program includes it.
 * Included twice on purpose: the guards must make the second inclusion a no-op. */
#define IVM_LOADER_IMPLEMENTATION
#include "ivm.h"
#include "ivm.h"
