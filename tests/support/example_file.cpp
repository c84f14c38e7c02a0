#include "support/example_file.h"

#include <algorithm>
#include <cinttypes>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "ivm.h"
#include "writer.h"

#ifndef IVM_SOURCE_DIR
#error "IVM_SOURCE_DIR must name the source tree"
#endif

namespace ivm::test {

PreparedMesh makeExampleMesh() {
    PreparedMesh m;
    m.frame.translation[0] = 100.0;
    m.frame.translation[1] = -20.0;
    m.frame.translation[2] = 5.25;
    m.frame.origin_mode = IVM_ORIGIN_LOCAL;
    m.frame.reserved = 0;

    ivm_cluster c0{};
    c0.origin[0] = 0.5;
    c0.first_triangle = 0;
    c0.triangle_count = 2;
    c0.first_vertex = 0;
    c0.vertex_count = 3;
    for (int k = 0; k < 3; ++k) {
        c0.bounds_min[k] = 0.0f;
        c0.bounds_max[k] = 1.0f;
    }
    ivm_cluster c1{};
    c1.origin[0] = 2.0;
    c1.first_triangle = 2;
    c1.triangle_count = 1;
    c1.first_vertex = 3;
    c1.vertex_count = 3;
    c1.bounds_min[0] = 1.0f;
    c1.bounds_min[1] = 0.0f;
    c1.bounds_min[2] = 0.0f;
    for (int k = 0; k < 3; ++k) c1.bounds_max[k] = 1.0f;
    m.clusters = {c0, c1};

    m.record_format = IVM_RECORD_IVM12;
    m.indices = {0, 1, 2, /**/ 0, 1, 1, /**/ 3, 4, 5};
    m.positions = {1, 0, 0, 0, 1, 0, 0, 0, 1, /* cluster 1 */ 1, 0, 0, 1, 1, 0, 1, 1, 1};
    // Rows (r_k, q'_k). Triangle 0: M = I. Triangle 2: M = [[1 1 1] [0 1 1] [0 0 1]] (columns are the
    // vertices), M^-1 = [[1 -1 0] [0 1 -1] [0 0 1]], q' = r0 + r1 + r2 = (1, 0, 0): the plane x = 1.
    m.records = {
        1, 0, 0, 1, /**/ 0, 1, 0, 1, /**/ 0, 0, 1, 1,   // triangle 0
        0, 0, 0, 0, /**/ 0, 0, 0, 0, /**/ 0, 0, 0, 0,   // triangle 1: degenerate, all zero bits
        1, -1, 0, 1, /**/ 0, 1, -1, 0, /**/ 0, 0, 1, 0  // triangle 2
    };
    m.triangle_flags = {0, IVM_TRI_DEGENERATE | IVM_TRI_REPEATED_INDEX, 0};
    m.source_triangles = {0, 2, 1};
    m.source_vertices = {0, 1, 2, 3, 4, 5};
    m.metadata_json = "{\"source\":\"example.obj\"}";
    return m;
}

namespace {

// The shortest "%g" text that reads back as the same value; plain notation where it is as exact
// ("100", not "1e+02").
std::string shortest(double v, int max_digits, bool is_float) {
    char buf[64];
    for (int p = 1; p <= max_digits; ++p) {
        std::snprintf(buf, sizeof buf, "%.*g", p, v);
        const bool same = is_float ? std::strtof(buf, nullptr) == static_cast<float>(v) : std::strtod(buf, nullptr) == v;
        if (v != v || ((same && !std::strchr(buf, 'e')) || (same && (v > 1e15 || v < -1e15 || (v < 1e-4 && v > -1e-4)))))
            break;
    }
    return buf;
}
std::string shortestFloat(float v) { return shortest(static_cast<double>(v), 9, true); }
std::string shortestDouble(double v) { return shortest(v, 17, false); }

std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string format(const char* fmt, ...) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    return buf;
}

std::string typeName(uint32_t type) {
    char name[5];
    ivm_section_type_name(type, name);
    return name;
}

class Dumper {
public:
    explicit Dumper(const std::vector<uint8_t>& b) : b_(b) {}

    // One line: offset, up to 16 bytes, annotation.
    void line(uint64_t at, size_t n, const std::string& what) {
        std::string bytes;
        for (size_t i = 0; i < n; ++i) bytes += format(i ? " %02x" : "%02x", b_[at + i]);
        std::string s = format("%06" PRIx64 "  %-47s  %s", at, bytes.c_str(), what.c_str());
        while (!s.empty() && s.back() == ' ') s.pop_back();
        out_ += s + "\n";
    }
    void heading(const std::string& text) { out_ += "== " + text + " ==\n"; }

    uint32_t u32(uint64_t at) const { return get32(b_, at); }
    uint64_t u64(uint64_t at) const { return get64(b_, at); }
    float f32(uint64_t at) const {
        float v;
        std::memcpy(&v, &b_[at], 4);
        return v;
    }
    double f64(uint64_t at) const {
        double v;
        std::memcpy(&v, &b_[at], 8);
        return v;
    }
    std::string vec3(uint64_t at) const {
        return "(" + shortestFloat(f32(at)) + ", " + shortestFloat(f32(at + 4)) + ", " + shortestFloat(f32(at + 8)) + ")";
    }

    // Bytes [from, to) that belong to no field: zero runs collapse to one line.
    void gap(uint64_t from, uint64_t to) {
        if (from >= to) return;
        bool zero = true;
        for (uint64_t i = from; i < to; ++i) zero = zero && b_[i] == 0;
        if (zero) {
            std::string s = format("%06" PRIx64 "  %-47s  padding: %" PRIu64 " zero bytes, up to 0x%" PRIx64, from,
                                   "00 ..", to - from, to);
            out_ += s + "\n";
            return;
        }
        for (uint64_t at = from; at < to; at += 16) line(at, static_cast<size_t>(std::min<uint64_t>(16, to - at)), "padding (not zero)");
    }

    void raw(uint64_t at, uint64_t size, const std::string& what) {
        for (uint64_t i = 0; i < size; i += 16)
            line(at + i, static_cast<size_t>(std::min<uint64_t>(16, size - i)), i ? std::string() : what);
    }

    std::string out_;

private:
    const std::vector<uint8_t>& b_;
};

std::string flagNames(uint8_t f) {
    static const struct {
        uint8_t bit;
        const char* name;
    } names[] = {{IVM_TRI_DEGENERATE, "DEGENERATE"},     {IVM_TRI_ZERO_AREA, "ZERO_AREA"},
                 {IVM_TRI_REPEATED_INDEX, "REPEATED_INDEX"}, {IVM_TRI_NON_FINITE, "NON_FINITE"},
                 {IVM_TRI_UNREPRESENTABLE, "UNREPRESENTABLE"}, {IVM_TRI_ILL_CONDITIONED, "ILL_CONDITIONED"}};
    std::string s;
    for (const auto& n : names)
        if (f & n.bit) s += (s.empty() ? "" : " | ") + std::string(n.name);
    if (f & ~IVM_TRI_KNOWN_MASK) s += (s.empty() ? "" : " | ") + std::string("unknown bits");
    return s.empty() ? "none" : s;
}

void dumpPayload(Dumper& d, const ivm_section& s, uint32_t index) {
    const uint64_t at = s.offset;
    switch (s.type) {
    case IVM_SECTION_ORIG:
        d.heading(format("ORIG payload: the mesh frame, %" PRIu64 " bytes at 0x%06" PRIx64, s.size, at));
        for (int k = 0; k < 3; ++k)
            d.line(at + 8 * k, 8, format("translation.%c = %s (float64)", "xyz"[k], shortestDouble(d.f64(at + 8 * k)).c_str()));
        d.line(at + 24, 4, format("origin_mode = %u (%s)", d.u32(at + 24), d.u32(at + 24) == IVM_ORIGIN_LOCAL ? "LOCAL" : d.u32(at + 24) == IVM_ORIGIN_GLOBAL ? "GLOBAL" : "unknown"));
        d.line(at + 28, 4, format("reserved = %u", d.u32(at + 28)));
        break;
    case IVM_SECTION_CLUS:
        d.heading(format("CLUS payload: %" PRIu64 " clusters of 64 bytes at 0x%06" PRIx64, s.count, at));
        for (uint64_t c = 0; c < s.count; ++c) {
            const uint64_t e = at + c * IVM_CLUS_STRIDE;
            for (int k = 0; k < 3; ++k)
                d.line(e + 8 * k, 8, format("cluster %" PRIu64 " origin.%c = %s (float64)", c, "xyz"[k], shortestDouble(d.f64(e + 8 * k)).c_str()));
            d.line(e + 24, 8, format("cluster %" PRIu64 " first_triangle = %u, triangle_count = %u", c, d.u32(e + 24), d.u32(e + 28)));
            d.line(e + 32, 8, format("cluster %" PRIu64 " first_vertex = %u, vertex_count = %u", c, d.u32(e + 32), d.u32(e + 36)));
            d.line(e + 40, 12, format("cluster %" PRIu64 " bounds_min = %s", c, d.vec3(e + 40).c_str()));
            d.line(e + 52, 12, format("cluster %" PRIu64 " bounds_max = %s", c, d.vec3(e + 52).c_str()));
        }
        break;
    case IVM_SECTION_IVMR: {
        const bool twelve = s.format == IVM_RECORD_IVM12;
        d.heading(format("IVMR payload: %" PRIu64 " %s records of %u bytes at 0x%06" PRIx64, s.count, twelve ? "IVM12" : "IVM9", s.stride, at));
        const uint32_t row = twelve ? 16u : 12u;
        for (uint64_t t = 0; t < s.count; ++t)
            for (uint32_t k = 0; k < 3; ++k) {
                const uint64_t e = at + t * s.stride + k * row;
                std::string what = format("triangle %" PRIu64 " r%u = %s", t, k, d.vec3(e).c_str());
                if (twelve) what += format(", q'%u = %s", k, shortestFloat(d.f32(e + 12)).c_str());
                d.line(e, row, what);
            }
        break;
    }
    case IVM_SECTION_TRIS:
        d.heading(format("TRIS payload: %" PRIu64 " triangles of 3 x uint32 at 0x%06" PRIx64, s.count, at));
        for (uint64_t t = 0; t < s.count; ++t) {
            const uint64_t e = at + t * 12;
            d.line(e, 12, format("triangle %" PRIu64 ": vertices %u %u %u", t, d.u32(e), d.u32(e + 4), d.u32(e + 8)));
        }
        break;
    case IVM_SECTION_VPOS:
    case IVM_SECTION_VNRM:
        d.heading(format("%s payload: %" PRIu64 " vertices of 3 x float32 at 0x%06" PRIx64, typeName(s.type).c_str(), s.count, at));
        for (uint64_t v = 0; v < s.count; ++v)
            d.line(at + v * 12, 12, format("vertex %" PRIu64 " %s %s", v, s.type == IVM_SECTION_VPOS ? "local position" : "normal", d.vec3(at + v * 12).c_str()));
        break;
    case IVM_SECTION_VUV0:
        d.heading(format("VUV0 payload: %" PRIu64 " vertices of 2 x float32 at 0x%06" PRIx64, s.count, at));
        for (uint64_t v = 0; v < s.count; ++v)
            d.line(at + v * 8, 8, format("vertex %" PRIu64 " uv = (%s, %s)", v, shortestFloat(d.f32(at + v * 8)).c_str(), shortestFloat(d.f32(at + v * 8 + 4)).c_str()));
        break;
    case IVM_SECTION_TFLG:
        d.heading(format("TFLG payload: %" PRIu64 " triangle flags of 1 byte at 0x%06" PRIx64, s.count, at));
        for (uint64_t t = 0; t < s.count; ++t) {
            const uint8_t f = static_cast<const uint8_t*>(s.data)[t];
            d.line(at + t, 1, format("triangle %" PRIu64 " flags = 0x%02x (%s)", t, f, flagNames(f).c_str()));
        }
        break;
    case IVM_SECTION_TSRC:
    case IVM_SECTION_VSRC: {
        const bool tri = s.type == IVM_SECTION_TSRC;
        d.heading(format("%s payload: %" PRIu64 " source %s indices of uint32 at 0x%06" PRIx64, typeName(s.type).c_str(), s.count, tri ? "triangle" : "vertex", at));
        for (uint64_t i = 0; i < s.count; ++i)
            d.line(at + 4 * i, 4, format("%s %" PRIu64 " = source %s %u", tri ? "triangle" : "vertex", i, tri ? "triangle" : "vertex", d.u32(at + 4 * i)));
        break;
    }
    case IVM_SECTION_TERR:
        d.heading(format("TERR payload: %" PRIu64 " error bounds of float32 at 0x%06" PRIx64, s.count, at));
        for (uint64_t t = 0; t < s.count; ++t)
            d.line(at + 4 * t, 4, format("triangle %" PRIu64 " error bound = %s", t, shortestFloat(d.f32(at + 4 * t)).c_str()));
        break;
    case IVM_SECTION_META: {
        d.heading(format("META payload: %" PRIu64 " bytes of UTF-8 JSON at 0x%06" PRIx64, s.size, at));
        const char* text = static_cast<const char*>(s.data);
        for (uint64_t i = 0; i < s.size; i += 16) {
            const size_t n = static_cast<size_t>(std::min<uint64_t>(16, s.size - i));
            std::string chunk;
            for (size_t j = 0; j < n; ++j) {
                const unsigned char c = static_cast<unsigned char>(text[i + j]);
                chunk += (c >= 0x20 && c < 0x7F) ? static_cast<char>(c) : '.';
            }
            d.line(at + i, n, "\"" + chunk + "\"");
        }
        break;
    }
    default:
        d.heading(format("%s payload (section %u, not interpreted): %" PRIu64 " bytes at 0x%06" PRIx64, typeName(s.type).c_str(), index, s.size, at));
        d.raw(at, s.size, "");
        break;
    }
}

}  // namespace

std::string annotatedDump(const std::vector<uint8_t>& bytes) {
    ivm_file file;
    if (ivm_parse(bytes.data(), bytes.size(), &file, nullptr) != IVM_OK) return {};
    Dumper d(bytes);
    d.heading("header: 64 bytes at 0x000000");
    d.line(0, 8, "identifier: \\x89 'I' 'V' 'M' \\r \\n ^Z \\n");
    d.line(8, 2, format("version_major = %u", file.version_major));
    d.line(10, 2, format("version_minor = %u", file.version_minor));
    d.line(12, 4, format("header_size = %u", d.u32(12)));
    d.line(16, 8, format("file_size = %" PRIu64, d.u64(16)));
    d.line(24, 8, format("section_table_offset = %" PRIu64, d.u64(24)));
    d.line(32, 4, format("section_count = %u", d.u32(32)));
    d.line(36, 4, format("section_entry_size = %u", d.u32(36)));
    d.line(40, 4, format("flags = %u", d.u32(40)));
    d.line(44, 4, format("table_checksum = 0x%08x (CRC-32C of bytes 64..%u)", d.u32(44),
                         IVM_HEADER_SIZE + file.section_count * IVM_SECTION_ENTRY_SIZE - 1));
    d.line(48, 12, "reserved[3] = 0, 0, 0");
    d.line(60, 4, format("header_checksum = 0x%08x (CRC-32C of bytes 0..59)", d.u32(60)));

    for (uint32_t i = 0; i < file.section_count; ++i) {
        ivm_section s;
        ivm_section_at(&file, i, &s);
        const uint64_t e = entryAt(i);
        d.heading(format("section table entry %u: 48 bytes at 0x%06" PRIx64, i, e));
        d.line(e, 4, format("type = \"%s\" (0x%08x)", typeName(s.type).c_str(), s.type));
        d.line(e + 4, 4, format("flags = %u%s", s.flags, s.flags & IVM_SECTION_FLAG_REQUIRED ? " (REQUIRED)" : ""));
        d.line(e + 8, 8, format("offset = %" PRIu64 " (0x%" PRIx64 ")", s.offset, s.offset));
        d.line(e + 16, 8, format("size = %" PRIu64, s.size));
        d.line(e + 24, 8, format("count = %" PRIu64, s.count));
        d.line(e + 32, 4, format("stride = %u", s.stride));
        std::string fmt = format("format = %u", s.format);
        if (s.type == IVM_SECTION_IVMR) fmt += s.format == IVM_RECORD_IVM12 ? " (IVM12)" : s.format == IVM_RECORD_IVM9 ? " (IVM9)" : "";
        d.line(e + 36, 4, fmt);
        d.line(e + 40, 4, format("checksum = 0x%08x (CRC-32C of the payload)", s.checksum));
        d.line(e + 44, 4, format("reserved = %u", get32(bytes, e + 44)));
    }

    uint64_t cursor = IVM_HEADER_SIZE + uint64_t{file.section_count} * IVM_SECTION_ENTRY_SIZE;
    for (uint32_t i = 0; i < file.section_count; ++i) {
        ivm_section s;
        ivm_section_at(&file, i, &s);
        if (!s.size) continue;
        d.gap(cursor, s.offset);
        dumpPayload(d, s, i);
        cursor = s.offset + s.size;
    }
    d.gap(cursor, file.size);
    d.out_ += format("end of file: %" PRIu64 " bytes\n", file.size);
    return d.out_;
}

std::string exampleSpecBlock() {
    std::string error;
    const std::vector<uint8_t> bytes = serializeIvm(makeExampleMesh(), &error);
    if (bytes.empty()) throw std::runtime_error("example mesh does not serialize: " + error);
    return "```text\n" + annotatedDump(bytes) + "```\n";
}

std::string sourcePath(const std::string& relative) { return std::string(IVM_SOURCE_DIR) + "/" + relative; }

std::vector<uint8_t> readFileBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("cannot read " + path);
    return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// ---- editing ------------------------------------------------------------------------------------

uint64_t get64(const std::vector<uint8_t>& b, size_t at) {
    uint64_t v;
    std::memcpy(&v, &b.at(at + 7) - 7, 8);
    return v;
}
uint32_t get32(const std::vector<uint8_t>& b, size_t at) {
    uint32_t v;
    std::memcpy(&v, &b.at(at + 3) - 3, 4);
    return v;
}
void put64(std::vector<uint8_t>& b, size_t at, uint64_t v) { std::memcpy(&b.at(at + 7) - 7, &v, 8); }
void put32(std::vector<uint8_t>& b, size_t at, uint32_t v) { std::memcpy(&b.at(at + 3) - 3, &v, 4); }
void put16(std::vector<uint8_t>& b, size_t at, uint16_t v) { std::memcpy(&b.at(at + 1) - 1, &v, 2); }
void putFloat(std::vector<uint8_t>& b, size_t at, float v) { std::memcpy(&b.at(at + 3) - 3, &v, 4); }
void putDouble(std::vector<uint8_t>& b, size_t at, double v) { std::memcpy(&b.at(at + 7) - 7, &v, 8); }

size_t entryAt(uint32_t index, uint32_t field_offset) {
    return IVM_HEADER_SIZE + size_t{index} * IVM_SECTION_ENTRY_SIZE + field_offset;
}

int findEntry(const std::vector<uint8_t>& b, uint32_t type) {
    const uint32_t n = get32(b, 32);
    for (uint32_t i = 0; i < n && entryAt(i + 1) <= b.size(); ++i)
        if (get32(b, entryAt(i)) == type) return static_cast<int>(i);
    return -1;
}

size_t payloadOf(const std::vector<uint8_t>& b, uint32_t type) {
    const int i = findEntry(b, type);
    if (i < 0) throw std::runtime_error("no section " + typeName(type));
    return static_cast<size_t>(get64(b, entryAt(static_cast<uint32_t>(i), 8)));
}

std::vector<RawSection> extractSections(const std::vector<uint8_t>& bytes) {
    ivm_file file;
    if (ivm_parse(bytes.data(), bytes.size(), &file, nullptr) != IVM_OK) throw std::runtime_error("extractSections: file does not parse");
    std::vector<RawSection> out;
    for (uint32_t i = 0; i < file.section_count; ++i) {
        ivm_section s;
        ivm_section_at(&file, i, &s);
        RawSection r;
        r.type = s.type;
        r.flags = s.flags;
        r.stride = s.stride;
        r.format = s.format;
        r.count = s.count;
        if (s.size) r.payload.assign(static_cast<const uint8_t*>(s.data), static_cast<const uint8_t*>(s.data) + s.size);
        out.push_back(std::move(r));
    }
    return out;
}

std::vector<uint8_t> assembleIvm(const std::vector<RawSection>& sections) {
    const uint64_t table_end = IVM_HEADER_SIZE + sections.size() * uint64_t{IVM_SECTION_ENTRY_SIZE};
    std::vector<uint64_t> offsets(sections.size());
    uint64_t cursor = table_end;
    for (size_t i = 0; i < sections.size(); ++i) {
        const uint64_t size = sections[i].payload.size();
        offsets[i] = size ? (cursor + IVM_PAYLOAD_ALIGNMENT - 1) / IVM_PAYLOAD_ALIGNMENT * IVM_PAYLOAD_ALIGNMENT : 0;
        if (size) cursor = offsets[i] + size;
    }
    std::vector<uint8_t> b(cursor, 0);
    static const uint8_t identifier[8] = IVM_IDENTIFIER_BYTES;
    std::memcpy(b.data(), identifier, 8);
    put16(b, 8, IVM_FORMAT_VERSION_MAJOR);
    put16(b, 10, IVM_FORMAT_VERSION_MINOR);
    put32(b, 12, IVM_HEADER_SIZE);
    put64(b, 16, cursor);
    put64(b, 24, IVM_HEADER_SIZE);
    put32(b, 32, static_cast<uint32_t>(sections.size()));
    put32(b, 36, IVM_SECTION_ENTRY_SIZE);
    for (size_t i = 0; i < sections.size(); ++i) {
        const RawSection& s = sections[i];
        const size_t e = entryAt(static_cast<uint32_t>(i));
        if (!s.payload.empty()) std::memcpy(&b[offsets[i]], s.payload.data(), s.payload.size());
        put32(b, e + 0, s.type);
        put32(b, e + 4, s.flags);
        put64(b, e + 8, offsets[i]);
        put64(b, e + 16, s.payload.size());
        put64(b, e + 24, s.count);
        put32(b, e + 32, s.stride);
        put32(b, e + 36, s.format);
        put32(b, e + 40, ivm_crc32c(0, s.payload.data(), s.payload.size()));
    }
    fixTableChecksum(b);
    fixHeaderChecksum(b);
    return b;
}

void fixSectionChecksums(std::vector<uint8_t>& b) {
    if (b.size() < IVM_HEADER_SIZE) return;
    const uint64_t n = get32(b, 32);
    for (uint64_t i = 0; i < n && entryAt(static_cast<uint32_t>(i + 1)) <= b.size(); ++i) {
        const size_t e = entryAt(static_cast<uint32_t>(i));
        const uint64_t offset = get64(b, e + 8), size = get64(b, e + 16);
        if (offset > b.size() || size > b.size() - offset) continue;
        put32(b, e + 40, ivm_crc32c(0, b.data() + offset, static_cast<size_t>(size)));
    }
}

void fixTableChecksum(std::vector<uint8_t>& b) {
    if (b.size() < IVM_HEADER_SIZE) return;
    const uint64_t n = get32(b, 32);
    const uint64_t end = IVM_HEADER_SIZE + n * IVM_SECTION_ENTRY_SIZE;
    if (end > b.size()) return;
    put32(b, 44, ivm_crc32c(0, b.data() + IVM_HEADER_SIZE, static_cast<size_t>(end - IVM_HEADER_SIZE)));
}

void fixHeaderChecksum(std::vector<uint8_t>& b) {
    if (b.size() < IVM_HEADER_SIZE) return;
    put32(b, 60, ivm_crc32c(0, b.data(), 60));
}

void fixAllChecksums(std::vector<uint8_t>& b) {
    fixSectionChecksums(b);
    fixTableChecksum(b);
    fixHeaderChecksum(b);
}

}  // namespace ivm::test
