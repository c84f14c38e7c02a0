/* The header alone, as a C++17 user that only declares and calls sees it. */
#include "ivm.h"

int ivm_compile_check_plain(const void* data, size_t size);
int ivm_compile_check_plain(const void* data, size_t size) {
    ivm_file file;
    ivm_diagnostic diag;
    ivm_section section;
    char name[5];
    if (ivm_parse(data, size, &file, &diag) != IVM_OK) return static_cast<int>(ivm_result_rule(diag.result));
    ivm_section_type_name(IVM_SECTION_TRIS, name);
    if (!ivm_find_section(&file, IVM_SECTION_IVMR, &section)) return -1;
    return ivm_validate(&file, IVM_CHECK_ALL, nullptr) == IVM_OK ? static_cast<int>(ivm_crc32c(0, name, 4)) : -2;
}
