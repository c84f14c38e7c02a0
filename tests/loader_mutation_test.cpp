// Damage of every kind to valid files. Whatever the bytes, ivm_parse and ivm_validate must return (never
// crash, never read outside the buffer: run these under scripts/sanitize.sh), and whenever they accept
// a file, every view lies inside the buffer and, after validation, every index inside its array.
//
// Raw damage is caught by the checksums; each mutation is therefore tried twice, once raw and once
// with the checksums recomputed afterwards, so that the structural and data checks behind them run.
#include <gtest/gtest.h>

#include <random>

#include "ivm.h"
#include "support/example_file.h"
#include "support/loader_checks.h"

namespace ivm::test {
namespace {

using Bytes = std::vector<uint8_t>;

enum class Recompute { kNone, kTableHeader, kAll };

// Runs one mutant; fails the test on a broken promise. Returns the result.
ivm_result check(Bytes b, Recompute how, const std::string& what) {
    if (how == Recompute::kAll) fixSectionChecksums(b);
    if (how != Recompute::kNone) {
        fixTableChecksum(b);
        fixHeaderChecksum(b);
    }
    std::string problem;
    const ivm_result r = parseAndValidate(b, &problem);
    EXPECT_EQ(problem, "") << what;
    return r;
}

size_t tableEnd(const Bytes& b) { return IVM_HEADER_SIZE + size_t{get32(b, 32)} * IVM_SECTION_ENTRY_SIZE; }

// Every single-bit flip of the header and the section table. CRC-32C detects every single-bit error, so
// raw flips must all fail; with checksums recomputed a few stay valid (the minor version, a REQUIRED
// flag on a known section, an unknown optional type) and none may break a promise.
TEST(LoaderMutation, EveryBitFlipOfHeaderAndTable) {
    for (const Bytes& original : {exampleBytes(), fullExampleBytes()}) {
        const size_t end = tableEnd(original);
        int accepted = 0;
        for (size_t at = 0; at < end; ++at)
            for (int bit = 0; bit < 8; ++bit) {
                Bytes b = original;
                b[at] ^= static_cast<uint8_t>(1u << bit);
                const std::string what = "byte " + std::to_string(at) + " bit " + std::to_string(bit);
                EXPECT_NE(check(b, Recompute::kNone, what + " raw"), IVM_OK) << what;
                if (check(b, Recompute::kTableHeader, what + " with checksums") == IVM_OK) ++accepted;
            }
        EXPECT_LT(accepted, static_cast<int>(end));  // nearly everything is caught
    }
}

// Random values for every byte, and values chosen to break arithmetic for every 4- and 8-byte field.
TEST(LoaderMutation, RandomAndEdgeValuesInHeaderAndTable) {
    std::mt19937_64 rng(20261213);
    const Bytes original = fullExampleBytes();
    const size_t end = tableEnd(original);
    for (size_t at = 0; at < end; ++at)
        for (int i = 0; i < 6; ++i) {
            Bytes b = original;
            b[at] = static_cast<uint8_t>(rng());
            const std::string what = "byte " + std::to_string(at) + " = " + std::to_string(b[at]);
            check(b, Recompute::kNone, what);
            check(b, Recompute::kTableHeader, what);
        }
    const uint64_t size = original.size();
    const uint64_t edge[] = {0,          1,           7,           8,           63,          64,
                             65,         size - 1,    size,        size + 1,    size - 64,   0xFFFFFFFFull,
                             0x100000000ull, 1ull << 63, ~0ull,    ~0ull - 63,  ~0ull / 12,  ~0ull / 48 + 1};
    for (size_t at = 8; at + 4 <= end; at += 4) {
        for (uint64_t v : edge) {
            Bytes b = original;
            put32(b, at, static_cast<uint32_t>(v));
            check(b, Recompute::kTableHeader, "u32 at " + std::to_string(at) + " = " + std::to_string(v));
            if (at % 8 == 0 && at + 8 <= end) {
                put64(b, at, v);
                check(b, Recompute::kTableHeader, "u64 at " + std::to_string(at) + " = " + std::to_string(v));
            }
        }
    }
}

// Whole entries copied over other entries, and section counts and sizes changed together so that the
// size rule holds and the deeper rules are reached.
TEST(LoaderMutation, EntriesReplacedAndResized) {
    const Bytes original = fullExampleBytes();
    const uint32_t n = get32(original, 32);
    for (uint32_t i = 0; i < n; ++i)
        for (uint32_t j = 0; j < n; ++j) {
            Bytes b = original;
            std::copy(original.begin() + entryAt(j), original.begin() + entryAt(j + 1), b.begin() + entryAt(i));
            check(b, Recompute::kTableHeader, "entry " + std::to_string(j) + " over " + std::to_string(i));
        }
    for (uint32_t i = 0; i < n; ++i)
        for (uint64_t count : {0ull, 1ull, 2ull, 3ull, 4ull, 5ull, 6ull, 7ull, 100ull, 0xFFFFFFFFull, 0x100000000ull}) {
            Bytes b = original;
            put64(b, entryAt(i, 24), count);
            put64(b, entryAt(i, 16), count * get32(b, entryAt(i, 32)));
            check(b, Recompute::kAll, "entry " + std::to_string(i) + " count " + std::to_string(count));
        }
}

// Thousands of random payload mutations, validated: raw they are caught by the payload checksums or
// the padding check; with the checksums recomputed the data rules must catch or tolerate them.
TEST(LoaderMutation, RandomPayloadDamage) {
    std::mt19937_64 rng(42);
    for (const Bytes& original : {exampleBytes(), fullExampleBytes(), flatExampleBytes()}) {
        const size_t end = tableEnd(original);
        int raw_caught = 0, fixed_accepted = 0, unchanged = 0;
        const int rounds = 3000;
        for (int round = 0; round < rounds; ++round) {
            Bytes b = original;
            const int changes = 1 + static_cast<int>(rng() % 4);
            for (int c = 0; c < changes; ++c) {
                const size_t at = end + rng() % (b.size() - end);
                switch (rng() % 4) {
                case 0: b[at] ^= static_cast<uint8_t>(1u << (rng() % 8)); break;
                case 1: b[at] = static_cast<uint8_t>(rng()); break;
                case 2: b[at] = (at % 4 == 3) ? 0x7F : 0xFF; break;  // towards NaN / infinity / 2^32 - 1
                default:
                    if (at + 4 <= b.size()) put32(b, at & ~size_t{3}, static_cast<uint32_t>(rng() % 8));  // small indices
                    break;
                }
            }
            if (b == original) {
                ++unchanged;
                continue;
            }
            const std::string what = "payload round " + std::to_string(round);
            if (check(b, Recompute::kNone, what + " raw") != IVM_OK) ++raw_caught;
            if (check(b, Recompute::kAll, what + " fixed") == IVM_OK) ++fixed_accepted;
        }
        // A change inside a payload is caught by its CRC-32C (a miss has probability 2^-32 per mutant and
        // the seeds are fixed), a change confined to padding by the padding rule: nothing raw gets through.
        EXPECT_EQ(raw_caught, rounds - unchanged) << "some raw damage passed";
        EXPECT_LT(fixed_accepted, rounds);
    }
}

// Damage anywhere in the file at all (header, table and payloads together), with and without checksums.
TEST(LoaderMutation, RandomDamageAnywhere) {
    std::mt19937_64 rng(7);
    const Bytes original = fullExampleBytes();
    for (int round = 0; round < 2000; ++round) {
        Bytes b = original;
        const int changes = 1 + static_cast<int>(rng() % 8);
        for (int c = 0; c < changes; ++c) b[rng() % b.size()] = static_cast<uint8_t>(rng());
        if (rng() % 8 == 0) b.resize(rng() % b.size());
        const std::string what = "anywhere round " + std::to_string(round);
        check(b, Recompute::kNone, what);
        check(b, Recompute::kAll, what);
    }
}

}  // namespace
}  // namespace ivm::test
