/* libFuzzer target: ivm_parse, then every ivm_validate check, on arbitrary bytes. Each input runs twice:
 * as it is (the checksums reject nearly everything) and with its checksums recomputed, so that the
 * fuzzer reaches the structural and data checks behind them. Build: tests/fuzz/run_fuzzer.sh. */
#define IVM_LOADER_IMPLEMENTATION
#include "ivm.h"
#include "../support/fix_checksums.h"

#include <stdlib.h>
#include <string.h>

static void run(const uint8_t* b, size_t size) {
    ivm_file file;
    ivm_diagnostic diag;
    ivm_section s;
    uint32_t check, i;
    if (ivm_parse(b, size, &file, &diag) != IVM_OK) return;
    for (i = 0; i < file.section_count; ++i) ivm_section_at(&file, i, &s);
    for (check = 1; check < IVM_CHECK_ALL; check <<= 1) ivm_validate(&file, check, &diag);
    if (ivm_validate(&file, IVM_CHECK_ALL, &diag) == IVM_OK) {
        /* The promise: after both, every index is inside its array (ASan checks the reads). */
        volatile float sink = 0;
        for (i = 0; i < 3u * file.triangle_count; ++i) sink += file.positions[3u * file.indices[i]];
        (void)sink;
    }
}

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    /* An exact-size malloc'd copy: aligned for the loader, and its end is visible to ASan. */
    uint8_t* copy = (uint8_t*)malloc(size ? size : 1);
    if (!copy) return 0;
    if (size) memcpy(copy, data, size);
    run(copy, size);
    ivm_test_fix_checksums(copy, size);
    run(copy, size);
    free(copy);
    return 0;
}
