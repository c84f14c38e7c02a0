/* For the C test programs (fuzzer, zero-allocation proof): recompute every checksum of a possibly
 * damaged .ivm buffer, so that the loader's deeper structural and data rules get exercised instead
 * of the checksum rules alone. Reads only within [b, b + size), whatever the header says. */
#ifndef IVM_TEST_FIX_CHECKSUMS_H
#define IVM_TEST_FIX_CHECKSUMS_H

#include <stdint.h>
#include <string.h>

#include "ivm.h"

static void ivm_test_fix_checksums(uint8_t* b, size_t size) {
    uint32_t n, i, crc;
    if (size < 64) return;
    memcpy(&n, b + 32, 4);
    if (n <= IVM_MAX_SECTIONS && 64u + 48u * (size_t)n <= size) {
        for (i = 0; i < n; ++i) {
            uint64_t off, len;
            memcpy(&off, b + 64 + 48u * i + 8, 8);
            memcpy(&len, b + 64 + 48u * i + 16, 8);
            if (off <= size && len <= size - off) {
                crc = ivm_crc32c(0, b + off, (size_t)len);
                memcpy(b + 64 + 48u * i + 40, &crc, 4);
            }
        }
        crc = ivm_crc32c(0, b + 64, 48u * (size_t)n);
        memcpy(b + 44, &crc, 4);
    }
    crc = ivm_crc32c(0, b, 60);
    memcpy(b + 60, &crc, 4);
}

#endif
