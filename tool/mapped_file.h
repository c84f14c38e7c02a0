// A read-only memory map of a whole file: the loader's views borrow straight into it, so opening an
// .ivm file copies nothing. Empty files map to an empty, valid object (mmap refuses length 0).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace ivm {

class MappedFile {
public:
    MappedFile() = default;
    ~MappedFile();
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;
    MappedFile(MappedFile&& other) noexcept;
    MappedFile& operator=(MappedFile&& other) noexcept;

    // Maps `path`; on failure returns false and sets `error` ("cannot open (No such file or directory)").
    bool open(const std::string& path, std::string* error);

    const uint8_t* data() const { return data_; }
    size_t size() const { return size_; }

private:
    void reset();
    const uint8_t* data_ = nullptr;
    size_t size_ = 0;
    void* mapping_ = nullptr;
};

}  // namespace ivm
