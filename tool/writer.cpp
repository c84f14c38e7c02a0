#include "writer.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "ivm.h"
#include "large_buffer.h"
#include "validate_parallel.h"

namespace ivm {
namespace {

template <typename T>
SectionPayload section(uint32_t type, bool required, uint32_t stride, uint32_t format, const std::vector<T>& v,
                       size_t elements_per_item = 1) {
    const uint64_t count = v.size() / elements_per_item;
    return SectionPayload{type, required ? IVM_SECTION_FLAG_REQUIRED : 0u, stride, format, count,
                          v.empty() ? nullptr : v.data(), count * stride};
}

// Temporaries in flight, for the interrupt handler. A fixed table of plain char arrays, because a
// signal handler may only call async-signal-safe functions (unlink, write, _exit) and must not
// allocate or lock. A slot's path is written before its flag is raised and read only after.
constexpr int kMaxTemporaries = 256;
constexpr size_t kMaxTemporaryPath = 4096;
struct TemporarySlot {
    std::atomic<bool> used{false};
    char path[kMaxTemporaryPath];
};
TemporarySlot g_temporaries[kMaxTemporaries];

// Registers a temporary file; returns its slot, or -1 when the table is full or the path too long
// (the file is then simply not cleaned up by an interrupt).
int registerTemporary(const std::string& path) {
    if (path.size() >= kMaxTemporaryPath) return -1;
    for (int i = 0; i < kMaxTemporaries; ++i) {
        bool expected = false;
        if (g_temporaries[i].used.load(std::memory_order_relaxed)) continue;
        std::memcpy(g_temporaries[i].path, path.c_str(), path.size() + 1);
        if (g_temporaries[i].used.compare_exchange_strong(expected, true, std::memory_order_release)) return i;
    }
    return -1;
}

void releaseTemporary(int slot) {
    if (slot >= 0) g_temporaries[slot].used.store(false, std::memory_order_release);
}

extern "C" void onInterrupt(int) {
    for (TemporarySlot& slot : g_temporaries)
        if (slot.used.load(std::memory_order_acquire)) ::unlink(slot.path);
    static const char message[] = "ivm: interrupted; partial outputs removed\n";
    const ssize_t ignored = ::write(2, message, sizeof message - 1);
    (void)ignored;
    ::_exit(130);
}

uint64_t alignUp(uint64_t v) { return (v + IVM_PAYLOAD_ALIGNMENT - 1) / IVM_PAYLOAD_ALIGNMENT * IVM_PAYLOAD_ALIGNMENT; }

// Fields are written with memcpy at explicit offsets, never by dumping a struct: the layout is the
// one in loader/ivm.h, and the static asserts there tie these offsets to it.
void put32(std::vector<uint8_t>& b, size_t at, uint32_t v) { std::memcpy(&b[at], &v, 4); }
void put64(std::vector<uint8_t>& b, size_t at, uint64_t v) { std::memcpy(&b[at], &v, 8); }
void put16(std::vector<uint8_t>& b, size_t at, uint16_t v) { std::memcpy(&b[at], &v, 2); }

// Where layoutSections put each payload, and the CRC-32C it computed over the bytes it put there.
struct Layout {
    std::vector<uint64_t> offsets;
    std::vector<uint32_t> checksums;
};

// layoutIvm, telling where it put each payload and what its checksum is.
std::vector<uint8_t> layoutSections(const std::vector<SectionPayload>& sections, Layout* layout) {
    const uint64_t table_end = IVM_HEADER_SIZE + sections.size() * uint64_t{IVM_SECTION_ENTRY_SIZE};
    std::vector<uint64_t> offsets(sections.size());
    uint64_t cursor = table_end;
    for (size_t i = 0; i < sections.size(); ++i) {
        const uint64_t size = sections[i].size;
        offsets[i] = size ? alignUp(cursor) : 0;
        if (size) cursor = offsets[i] + size;
    }
    const uint64_t file_size = cursor;
    std::vector<uint32_t> checksums(sections.size(), 0);
    layout->offsets = offsets;

    std::vector<uint8_t> b;
    assignLarge(&b, file_size, uint8_t{0});  // zero padding everywhere
    // Payloads and their checksums, one section per task (disjoint bytes; each checksum is computed
    // in order over its own section, so nothing depends on the thread count). Each piece is checksummed
    // right after it is copied, while it is still in cache.
    tbb::parallel_for(tbb::blocked_range<size_t>(0, sections.size(), 1), [&](const tbb::blocked_range<size_t>& r) {
        constexpr uint64_t kPiece = 256 * 1024;
        for (size_t i = r.begin(); i < r.end(); ++i) {
            const uint8_t* from = static_cast<const uint8_t*>(sections[i].data);
            uint8_t* to = b.data() + offsets[i];
            uint32_t crc = 0;
            for (uint64_t done = 0; done < sections[i].size; done += kPiece) {
                const uint64_t n = std::min(kPiece, sections[i].size - done);
                std::memcpy(to + done, from + done, n);
                crc = ivm_crc32c(crc, to + done, n);
            }
            checksums[i] = crc;
        }
    });
    for (size_t i = 0; i < sections.size(); ++i) {
        const SectionPayload& s = sections[i];
        const uint64_t size = s.size;
        const size_t at = IVM_HEADER_SIZE + i * IVM_SECTION_ENTRY_SIZE;
        put32(b, at + 0, s.type);
        put32(b, at + 4, s.flags);
        put64(b, at + 8, offsets[i]);
        put64(b, at + 16, size);
        put64(b, at + 24, s.count);
        put32(b, at + 32, s.stride);
        put32(b, at + 36, s.format);
        put32(b, at + 40, size ? checksums[i] : 0u);
        put32(b, at + 44, 0);
    }
    static const uint8_t identifier[8] = IVM_IDENTIFIER_BYTES;
    std::memcpy(&b[0], identifier, 8);
    put16(b, 8, IVM_FORMAT_VERSION_MAJOR);
    // A BVHN of format 2 came with version 1.2 (SPEC 6.9.1): such a file says at least 1.2.
    uint16_t minor = IVM_FORMAT_VERSION_MINOR;
    for (const SectionPayload& s : sections)
        if (s.type == IVM_SECTION_BVHN && s.format == IVM_BVH_FORMAT_WIDE8_FLAT && minor < 2) minor = 2;
    put16(b, 10, minor);
    put32(b, 12, IVM_HEADER_SIZE);
    put64(b, 16, file_size);
    put64(b, 24, IVM_HEADER_SIZE);
    put32(b, 32, static_cast<uint32_t>(sections.size()));
    put32(b, 36, IVM_SECTION_ENTRY_SIZE);
    put32(b, 40, 0);
    put32(b, 44, ivm_crc32c(0, &b[IVM_HEADER_SIZE], table_end - IVM_HEADER_SIZE));
    put32(b, 60, ivm_crc32c(0, &b[0], 60));
    layout->checksums = std::move(checksums);
    return b;
}

}  // namespace

std::vector<uint8_t> layoutIvm(const std::vector<SectionPayload>& sections) {
    Layout layout;
    return layoutSections(sections, &layout);
}

std::vector<uint8_t> serializeIvm(const PreparedMesh& m, std::string* error) {
    const std::vector<ivm_frame> frame{m.frame};
    // Fixed order: small tables first, then the arrays a tracer reads, then the rest.
    std::vector<SectionPayload> sections = {
        section(IVM_SECTION_ORIG, true, IVM_ORIG_STRIDE, 0, frame),
        section(IVM_SECTION_CLUS, true, IVM_CLUS_STRIDE, 0, m.clusters),
    };
    // Optional, but what a tracer reads first: right after the small tables (SPEC.md section 8).
    if (!m.bvh.empty()) sections.push_back(section(IVM_SECTION_BVHN, false, IVM_BVH_STRIDE, m.bvh_format, m.bvh));
    for (const SectionPayload& s :
         {section(IVM_SECTION_IVMR, true, m.recordFloats() * 4u, m.record_format, m.records, m.recordFloats()),
          section(IVM_SECTION_TRIS, true, IVM_TRIS_STRIDE, 0, m.indices, 3),
          section(IVM_SECTION_VPOS, true, IVM_VPOS_STRIDE, 0, m.positions, 3),
          section(IVM_SECTION_TFLG, true, IVM_TFLG_STRIDE, 0, m.triangle_flags),
          section(IVM_SECTION_TSRC, true, IVM_TSRC_STRIDE, 0, m.source_triangles)})
        sections.push_back(s);
    if (!m.source_vertices.empty()) sections.push_back(section(IVM_SECTION_VSRC, false, IVM_VSRC_STRIDE, 0, m.source_vertices));
    if (!m.normals.empty()) sections.push_back(section(IVM_SECTION_VNRM, false, IVM_VNRM_STRIDE, 0, m.normals, 3));
    if (!m.texcoords.empty()) sections.push_back(section(IVM_SECTION_VUV0, false, IVM_VUV0_STRIDE, 0, m.texcoords, 2));
    if (!m.error_bounds.empty()) sections.push_back(section(IVM_SECTION_TERR, false, IVM_TERR_STRIDE, 0, m.error_bounds));
    if (!m.metadata_json.empty()) {
        sections.push_back(SectionPayload{IVM_SECTION_META, 0u, IVM_META_STRIDE, 0u, m.metadata_json.size(),
                                          m.metadata_json.data(), m.metadata_json.size()});
    }

    Layout layout;
    std::vector<uint8_t> b = layoutSections(sections, &layout);

    // The writer trusts nothing it made: parse and validate the bytes with the reader users will run,
    // every rule but one, and that one through an equivalent invariant. The payload checksums (rule
    // 18) are not recomputed: layoutSections computed each one over the output bytes themselves, right
    // after copying them into place (not over the source arrays), and nothing writes a payload byte
    // after that (the header and the table lie below the first payload). So rule 18 holds exactly when
    // the parsed table names, for every section, the offset, size and checksum layoutSections used,
    // and that is what is checked. A recomputation could disagree only if ivm_crc32c gave two answers
    // for the same bytes, and a wrong CRC would be wrong in both. It cost 0.011 s of 0.051 on the
    // dragon. `ivm check` and openIvm(IVM_CHECK_ALL) still recompute every checksum: a file on disk
    // may have changed since it was written.
    ivm_file file;
    ivm_diagnostic diag;
    ivm_result r = ivm_parse(b.data(), b.size(), &file, &diag);
    for (uint32_t i = 0; r == IVM_OK && i < file.section_count; ++i) {
        ivm_section s;
        r = ivm_section_at(&file, i, &s);
        if (r == IVM_OK && (s.size != sections[i].size || (s.size && (s.offset != layout.offsets[i] ||
                                                                      s.checksum != layout.checksums[i])))) {
            r = IVM_ERROR_SECTION_CHECKSUM;
            diag = ivm_diagnostic{r, s.type, s.offset, i};
        }
    }
    if (r == IVM_OK) r = validateInParallel(file, IVM_CHECK_ALL & ~IVM_CHECK_CHECKSUMS, &diag);
    if (r != IVM_OK) {
        if (error) {
            char type[5];
            ivm_section_type_name(diag.section_type, type);
            *error = std::string("writer produced an invalid file: ") + ivm_result_string(r) + " (" +
                     ivm_result_name(r) + ", rule " + std::to_string(ivm_result_rule(r)) + ", section " + type +
                     (diag.element != IVM_NO_LOCATION ? ", element " + std::to_string(diag.element) : std::string()) +
                     ")";
        }
        return {};
    }
    return b;
}

WriteStatus writeFileAtomic(const std::string& path, const std::vector<uint8_t>& bytes, bool overwrite,
                            std::string* error) {
    auto fail = [&](WriteStatus s, const std::string& why) {
        if (error) *error = why;
        return s;
    };
    struct stat st;
    if (!overwrite && ::stat(path.c_str(), &st) == 0)
        return fail(WriteStatus::kExists, "output exists (use --force to overwrite)");

    // The temporary lives in the same directory so that rename() is atomic; its name is unique per
    // process and target, so parallel jobs never share one.
    std::string tmp = path + ".tmp-" + std::to_string(::getpid());
    // Registered before it exists, released after it is gone (renamed or removed): an interrupt in
    // between removes it.
    struct Registration {
        int slot;
        ~Registration() { releaseTemporary(slot); }
    } registration{registerTemporary(tmp)};
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return fail(WriteStatus::kCannotWrite, std::string("cannot create output (") + std::strerror(errno) + ")");
    size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
        if (n < 0) {
            if (errno == EINTR) continue;
            const std::string why = std::strerror(errno);
            ::close(fd);
            ::unlink(tmp.c_str());
            return fail(WriteStatus::kCannotWrite, "cannot write output (" + why + ")");
        }
        done += static_cast<size_t>(n);
    }
    if (::fsync(fd) != 0 || ::close(fd) != 0) {
        const std::string why = std::strerror(errno);
        ::unlink(tmp.c_str());
        return fail(WriteStatus::kCannotWrite, "cannot flush output (" + why + ")");
    }
    if (!overwrite && ::stat(path.c_str(), &st) == 0) {  // appeared meanwhile
        ::unlink(tmp.c_str());
        return fail(WriteStatus::kExists, "output exists (use --force to overwrite)");
    }
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
        const std::string why = std::strerror(errno);
        ::unlink(tmp.c_str());
        return fail(WriteStatus::kCannotWrite, "cannot rename output into place (" + why + ")");
    }
    return WriteStatus::kOk;
}

void removeTemporariesOnInterrupt() {
    struct sigaction action {};
    action.sa_handler = onInterrupt;
    sigemptyset(&action.sa_mask);
    ::sigaction(SIGINT, &action, nullptr);
    ::sigaction(SIGTERM, &action, nullptr);
}

}  // namespace ivm
