// The annotated dump of an .ivm file (`ivm inspect --dump`): one line per field of the header, of
// every table entry and of every element of the known sections, with runs of zero padding folded into
// one line. format/SPEC.md's worked example is this dump of the example file, checked by spec_test.
#include "dump.h"

#include <algorithm>
#include <cinttypes>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "ivm.h"

namespace ivm {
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

    // A little-endian field of type T at byte `at` (the host is little-endian: ivm_parse checked).
    template <typename T>
    T read(uint64_t at) const {
        T v;
        std::memcpy(&v, &b_[at], sizeof v);
        return v;
    }
    uint32_t u32(uint64_t at) const { return read<uint32_t>(at); }
    uint64_t u64(uint64_t at) const { return read<uint64_t>(at); }
    float f32(uint64_t at) const { return read<float>(at); }
    double f64(uint64_t at) const { return read<double>(at); }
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
    case IVM_SECTION_BVHN:
        if ((s.format != IVM_BVH_FORMAT_WIDE8 && s.format != IVM_BVH_FORMAT_WIDE8_FLAT) || s.stride != IVM_BVH_STRIDE ||
            s.count < 1)
            goto raw;
        if (s.format == IVM_BVH_FORMAT_WIDE8)
            d.heading(format("BVHN payload: header and %" PRIu64 " 8-wide nodes of 256 bytes at 0x%06" PRIx64, s.count - 1, at));
        else
            d.heading(format("BVHN payload (format 2, one tree in the mesh frame): header and %" PRIu64
                             " 8-wide nodes of 256 bytes at 0x%06" PRIx64,
                             s.count - 1, at));
        d.line(at + 0, 4, format("width = %u", d.u32(at)));
        d.line(at + 4, 4, format("top_node_count = %u", d.u32(at + 4)));
        d.line(at + 8, 4, format("cluster_refs = %u", d.u32(at + 8)));
        d.line(at + 12, 4, format("max_leaf_triangles = %u", d.u32(at + 12)));
        d.line(at + 16, 8, format("top_depth = %u, bottom_depth = %u", d.u32(at + 16), d.u32(at + 20)));
        d.line(at + 24, 8, format("reserved0 = %u, %u", d.u32(at + 24), d.u32(at + 28)));
        d.line(at + 32, 12, format("bounds_lo = %s (mesh frame)", d.vec3(at + 32).c_str()));
        d.line(at + 44, 12, format("bounds_hi = %s", d.vec3(at + 44).c_str()));
        for (uint64_t r = 56; r < IVM_BVH_STRIDE; r += 16) {
            const size_t n = static_cast<size_t>(std::min<uint64_t>(16, IVM_BVH_STRIDE - r));
            bool zero = true;
            for (size_t i = 0; i < n; i += 4) zero = zero && d.u32(at + r + i) == 0;
            d.line(at + r, n, zero ? "reserved1: 0" : "reserved1: NOT ZERO");
        }
        for (uint64_t e = 1; e < s.count; ++e) {
            const uint64_t n = at + e * IVM_BVH_STRIDE;
            static const char* planes[6] = {"lo.x", "lo.y", "lo.z", "hi.x", "hi.y", "hi.z"};
            for (int p = 0; p < 6; ++p)
                for (int half = 0; half < 2; ++half) {
                    const uint64_t f = n + 32 * p + 16 * half;
                    std::string v;
                    for (int i = 0; i < 4; ++i) v += (i ? ", " : "") + shortestFloat(d.f32(f + 4 * i));
                    d.line(f, 16, format("node %" PRIu64 " %s slots %d-%d = %s", e, planes[p], 4 * half, 4 * half + 3, v.c_str()));
                }
            for (int half = 0; half < 2; ++half) {
                std::string v;
                for (int i = 0; i < 4; ++i) {
                    const uint32_t child = d.u32(n + 192 + 16 * half + 4 * i), meta = d.u32(n + 224 + 16 * half + 4 * i);
                    v += i ? "; " : "";
                    if (child == IVM_BVH_EMPTY) v += "empty";
                    else if (meta == IVM_BVH_META_INNER) v += format("node %u", child);
                    else if (s.format == IVM_BVH_FORMAT_WIDE8_FLAT)
                        v += (meta & IVM_BVH_META_LEAF)
                                 ? format("cluster %u triangles %u+%u", (meta & ~IVM_BVH_META_LEAF) >> IVM_BVH_LEAF_CLUSTER_SHIFT,
                                          child, (meta & IVM_BVH_LEAF_COUNT_MASK) + 1)
                                 : format("meta 0x%08x?", meta);
                    else if (meta & IVM_BVH_META_CLUSTER) v += format("cluster %u root %u", meta & IVM_BVH_META_INDEX_MASK, child);
                    else v += format("triangles %u+%u", child, meta);
                }
                d.line(n + 192 + 16 * half, 16, format("node %" PRIu64 " child slots %d-%d: %s", e, 4 * half, 4 * half + 3, v.c_str()));
            }
            for (int half = 0; half < 2; ++half)
                d.line(n + 224 + 16 * half, 16, format("node %" PRIu64 " meta slots %d-%d", e, 4 * half, 4 * half + 3));
        }
        break;
    default:
    raw:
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
        const uint64_t e = IVM_HEADER_SIZE + uint64_t{i} * IVM_SECTION_ENTRY_SIZE;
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
        d.line(e + 44, 4, format("reserved = %u", d.u32(e + 44)));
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

}  // namespace ivm
