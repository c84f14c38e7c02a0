/* A strict C99 program that uses the loader the way a C consumer would: read a file into memory,
 * parse, validate, walk the views. Exit status 0 when tests/data/example.ivm reads as expected. */
#define IVM_LOADER_IMPLEMENTATION
#include "ivm.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int fail(const char* what) {
    fprintf(stderr, "read_example: %s\n", what);
    return 1;
}

int main(int argc, char** argv) {
    FILE* f;
    long size;
    void* bytes;
    ivm_file file;
    ivm_diagnostic diag;
    ivm_result r;
    uint32_t t, k;
    if (argc != 2) return fail("usage: read_example FILE");
    f = fopen(argv[1], "rb");
    if (!f) return fail("cannot open the file");
    if (fseek(f, 0, SEEK_END) != 0 || (size = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) return fail("cannot size the file");
    bytes = malloc(size ? (size_t)size : 1u); /* malloc's alignment is enough (8 is required) */
    if (!bytes || fread(bytes, 1, (size_t)size, f) != (size_t)size) return fail("cannot read the file");
    fclose(f);

    r = ivm_parse(bytes, (size_t)size, &file, &diag);
    if (r == IVM_OK) r = ivm_validate(&file, IVM_CHECK_ALL, &diag);
    if (r != IVM_OK) {
        fprintf(stderr, "read_example: %s (%s, rule %u)\n", ivm_result_string(r), ivm_result_name(r), (unsigned)ivm_result_rule(r));
        return 1;
    }
    printf("version %u.%u, %u sections, %u triangles, %u vertices, %u clusters, IVM%u records\n", (unsigned)file.version_major,
           (unsigned)file.version_minor, (unsigned)file.section_count, (unsigned)file.triangle_count,
           (unsigned)file.vertex_count, (unsigned)file.cluster_count, (unsigned)file.record_floats);
    if (file.triangle_count != 3u || file.vertex_count != 6u || file.cluster_count != 2u) return fail("unexpected counts");
    if (file.record_format != IVM_RECORD_IVM12 || file.frame->translation[0] != 100.0) return fail("unexpected frame or records");
    /* Intersect triangle 2 (plane x = 1 in cluster 1) with the ray o = (0, 0.5, 0.25), d = (1, 0, 0):
     * t = (1 - q'.o) / (q'.d) = 1, b = (0.5, 0.25, 0.25). */
    {
        const float o[3] = {0.0f, 0.5f, 0.25f}, d[3] = {1.0f, 0.0f, 0.0f};
        const float* rec = file.records + 2u * file.record_floats;
        float qo = 0, qd = 0, tt, b[3];
        for (k = 0; k < 3; ++k) {
            qo += rec[4 * k + 3] * o[k];
            qd += rec[4 * k + 3] * d[k];
        }
        tt = (1.0f - qo) / qd;
        for (k = 0; k < 3; ++k) b[k] = rec[4 * k] * (o[0] + tt * d[0]) + rec[4 * k + 1] * (o[1] + tt * d[1]) + rec[4 * k + 2] * (o[2] + tt * d[2]);
        if (tt != 1.0f || b[0] != 0.5f || b[1] != 0.25f || b[2] != 0.25f) return fail("the example ray misses triangle 2");
    }
    for (t = 0; t < file.triangle_count; ++t)
        for (k = 0; k < 3; ++k)
            if (file.indices[3 * t + k] >= file.vertex_count) return fail("index out of range after validation");
    if (file.metadata_size == 0 || file.metadata[0] != '{') return fail("no META");
    /* In C any int converts to the enum: names of values outside the list are defined too. */
    if (strcmp(ivm_result_name((ivm_result)999), "IVM_UNKNOWN_RESULT") != 0 || ivm_result_rule((ivm_result)999) != 0)
        return fail("out-of-range result names");
    free(bytes);
    return 0;
}
