/* A program outside the project: reads an .ivm file with the installed header alone. */
#define IVM_LOADER_IMPLEMENTATION
#include <ivm.h>

#include <stdio.h>
#include <stdlib.h>

int main(int argc, char** argv) {
    FILE* f;
    long n;
    void* bytes;
    ivm_file file;
    ivm_diagnostic diag;
    ivm_result r;
    if (argc != 2) return 2;
    f = fopen(argv[1], "rb");
    if (!f) return 1;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    bytes = malloc((size_t)n);
    if (!bytes || fread(bytes, 1, (size_t)n, f) != (size_t)n) return 1;
    fclose(f);
    r = ivm_parse(bytes, (size_t)n, &file, &diag);
    if (r == IVM_OK) r = ivm_validate(&file, IVM_CHECK_ALL, &diag);
    printf("%s: %s, %u triangles, %u clusters\n", argv[1], ivm_result_name(r), file.triangle_count, file.cluster_count);
    free(bytes);
    return r == IVM_OK && file.triangle_count > 0 ? 0 : 1;
}
