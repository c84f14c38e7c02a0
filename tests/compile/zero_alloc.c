/* Proof that ivm_parse and ivm_validate allocate nothing.
 *
 * Every allocation of the process is counted: this program defines malloc, calloc, realloc, free,
 * posix_memalign, aligned_alloc, memalign and valloc itself. An executable's definitions interpose on
 * glibc's for the whole process (libc's own internal calls and libstdc++'s operator new go through
 * them too); they forward to glibc's __libc_* entry points. Under AddressSanitizer, which owns malloc,
 * the sanitizer's allocation hook counts instead. The counter is read before and after each call of
 * the loader; the program first proves that the counter works (a malloc, a calloc, a realloc and an
 * fopen between two snapshots must be seen), then runs the loader over the valid file, every truncated
 * prefix, every single-bit flip of header and table (raw and with checksums fixed) and payload
 * damage, and fails if any call allocated.
 *
 * Also checked statically by the symbols test (undefined_symbols.cmake): the implementation's object
 * file references no allocator at all. */
#define _GNU_SOURCE 1
#define IVM_LOADER_IMPLEMENTATION
#include "ivm.h"
#include "../support/fix_checksums.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static volatile unsigned long allocations;

#if defined(__SANITIZE_ADDRESS__)
#define IVM_ZA_SANITIZER 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define IVM_ZA_SANITIZER 1
#endif
#endif

#ifdef IVM_ZA_SANITIZER
void __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, size_t),
                                               void (*free_hook)(const volatile void*));
static void count_malloc(const volatile void* p, size_t n) {
    (void)p;
    (void)n;
    ++allocations;
}
static void count_free(const volatile void* p) { (void)p; }
static void install_counter(void) { __sanitizer_install_malloc_and_free_hooks(count_malloc, count_free); }
static const char* counter_kind(void) { return "sanitizer allocation hook"; }
#else
extern void* __libc_malloc(size_t);
extern void* __libc_calloc(size_t, size_t);
extern void* __libc_realloc(void*, size_t);
extern void* __libc_memalign(size_t, size_t);
extern void __libc_free(void*);
void* malloc(size_t n) {
    ++allocations;
    return __libc_malloc(n);
}
void* calloc(size_t n, size_t m) {
    ++allocations;
    return __libc_calloc(n, m);
}
void* realloc(void* p, size_t n) {
    ++allocations;
    return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
void* memalign(size_t a, size_t n) {
    ++allocations;
    return __libc_memalign(a, n);
}
void* aligned_alloc(size_t a, size_t n) {
    ++allocations;
    return __libc_memalign(a, n);
}
void* valloc(size_t n) {
    ++allocations;
    return __libc_memalign(4096, n);
}
int posix_memalign(void** out, size_t a, size_t n) {
    ++allocations;
    *out = __libc_memalign(a, n);
    return *out ? 0 : 12 /* ENOMEM */;
}
static void install_counter(void) {}
static const char* counter_kind(void) { return "interposed malloc family"; }
#endif

static unsigned long calls, failures;

/* One parse (and validate when it succeeds) between two snapshots of the counter. */
static ivm_result run(const uint8_t* b, size_t size) {
    ivm_file file;
    ivm_diagnostic diag;
    ivm_result r;
    const unsigned long before = allocations;
    r = ivm_parse(b, size, &file, &diag);
    if (r == IVM_OK) r = ivm_validate(&file, IVM_CHECK_ALL, &diag);
    if (allocations != before) {
        ++failures;
        fprintf(stderr, "zero_alloc: %lu allocation(s) during parse/validate of %zu bytes\n", allocations - before, size);
    }
    ++calls;
    return r;
}

int main(int argc, char** argv) {
    FILE* f;
    uint8_t *original, *work;
    long size;
    size_t n, at;
    unsigned long before;
    int bit;
    if (argc != 2) {
        fprintf(stderr, "usage: zero_alloc FILE.ivm\n");
        return 2;
    }
    install_counter();

    /* The counter must see allocations, or its silence proves nothing. */
    before = allocations;
    {
        void* volatile p = malloc(24);
        void* volatile q = calloc(3, 8);
        p = realloc(p, 4096);
        free(p);
        free(q);
    }
    f = fopen(argv[1], "rb"); /* glibc allocates the FILE and its buffer */
    if (!f) {
        fprintf(stderr, "zero_alloc: cannot open %s\n", argv[1]);
        return 2;
    }
    if (allocations - before < 4) {
        fprintf(stderr, "zero_alloc: the allocation counter (%s) missed allocations: saw %lu of at least 4\n", counter_kind(),
                allocations - before);
        return 1;
    }
    if (fseek(f, 0, SEEK_END) != 0 || (size = ftell(f)) <= 0 || fseek(f, 0, SEEK_SET) != 0) return 2;
    original = (uint8_t*)malloc((size_t)size);
    work = (uint8_t*)malloc((size_t)size + 1);
    if (!original || !work || fread(original, 1, (size_t)size, f) != (size_t)size) return 2;
    fclose(f);
    n = (size_t)size;

    if (run(original, n) != IVM_OK) {
        fprintf(stderr, "zero_alloc: %s does not validate\n", argv[1]);
        return 1;
    }
    for (at = 0; at < n; ++at) run(original, at); /* every prefix */
    memcpy(work, original, n);
    work[n] = 0;
    run(work, n + 1); /* one trailing byte */
    for (at = 0; at < n; ++at)
        for (bit = 0; bit < 8; ++bit) {
            memcpy(work, original, n);
            work[at] ^= (uint8_t)(1u << bit);
            run(work, n);
            ivm_test_fix_checksums(work, n);
            run(work, n);
        }
    run(NULL, 0);
    run(work + 4, n - 4); /* misaligned */
    printf("zero_alloc: %lu parse/validate calls, %lu with allocations (counter: %s)\n", calls, failures, counter_kind());
    free(original);
    free(work);
    return failures ? 1 : 0;
}
