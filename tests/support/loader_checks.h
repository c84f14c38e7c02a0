// Shared helpers of the loader tests (loader_*_test.cpp): exact-size heap copies, so that AddressSanitizer
// sees the end of every buffer, and the guarantees ivm_parse / ivm_validate make, stated as checks.
#pragma once

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "ivm.h"

namespace ivm::test {

// A malloc'd copy of exactly `size` bytes (malloc aligns to 16): one byte past the end is a heap
// overflow that ASan reports, unlike a std::vector whose capacity may be larger.
class ExactBuffer {
public:
    ExactBuffer(const uint8_t* data, size_t size)
        : size_(size), data_(static_cast<uint8_t*>(std::malloc(size ? size : 1))) {
        if (size) std::memcpy(data_, data, size);
    }
    explicit ExactBuffer(const std::vector<uint8_t>& b) : ExactBuffer(b.data(), b.size()) {}
    ~ExactBuffer() { std::free(data_); }
    ExactBuffer(const ExactBuffer&) = delete;
    ExactBuffer& operator=(const ExactBuffer&) = delete;
    const uint8_t* data() const { return data_; }
    size_t size() const { return size_; }

private:
    size_t size_;
    uint8_t* data_;
};

// The example file with every optional section the writer knows (VSRC, VNRM, VUV0, TERR, META) and,
// in fullExampleBytes(), BVHN of format 1.
std::vector<uint8_t> exampleBytes();
std::vector<uint8_t> fullExampleBytes();
// fullExampleBytes() with its BVHN replaced by a format 2 one (support/simple_bvh.h, leaves of one
// triangle): elements 0 header, 1 the root [inner -> 2, leaf of triangle 2 (cluster 1)], 2 the
// subtree of cluster 0 [leaf of triangle 0, leaf of the degenerate triangle 1].
std::vector<uint8_t> flatExampleBytes();

// Empty string when every view of a successfully parsed file lies inside [data, data + size), has the
// size its counts imply, and every required view is present; otherwise what is wrong.
std::string viewsInsideBuffer(const ivm_file& file, const uint8_t* data, size_t size);

// Empty string when a file that passed ivm_validate(IVM_CHECK_ALL) keeps the loader's promise: clusters
// tile triangles and vertices, every index is inside its cluster, degenerate records are zero.
std::string traceable(const ivm_file& file);

// Parses (and, when that succeeds, validates) a copy of exactly the given bytes and checks both
// promises above. Returns the first failing result (IVM_OK when the file is valid); `problem` receives
// a broken promise, which no input may ever produce.
ivm_result parseAndValidate(const std::vector<uint8_t>& bytes, std::string* problem);

}  // namespace ivm::test
