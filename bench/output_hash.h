// FNV-1a, 64 bit, of a converted file's bytes: what the conversion benchmarks compare across
// repetitions and thread counts to prove the same input gives the same bytes (enough to tell two
// byte strings apart here, not a security property).
#pragma once

#include <cstdint>
#include <vector>

namespace ivm::bench {

inline uint64_t hashBytes(const std::vector<uint8_t>& b) {
    uint64_t h = 1469598103934665603ull;
    for (const uint8_t x : b) {
        h ^= x;
        h *= 1099511628211ull;
    }
    return h;
}

}  // namespace ivm::bench
