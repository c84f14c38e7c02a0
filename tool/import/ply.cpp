// PLY reader (ascii, binary_little_endian, binary_big_endian). Written here rather than taken from
// OpenMesh because OpenMesh 9's PLY reader reads the "face" element only (files with "tristrips",
// e.g. cow.ply, lose every triangle), hands positions over as float32 (float64 coordinates are
// rounded), and does not understand old-Mac CR-only line ends in the header.
//
// What is read:
//   - the header: "ply", "format", "comment"/"obj_info" (ignored), "element", "property" (scalar or
//     list, types char/uchar/short/ushort/int/uint/float/double and the int8..float64 aliases),
//     "end_header"; lines with another first word are taken for comments (old Blender exports write
//     them without the keyword). Lines may end in LF, CR LF or a bare CR; in a header whose first
//     line ends in a bare CR, a CR alone ends end_header (binary data may begin with a 0x0A byte).
//   - vertex: x, y, z (any numeric type; stored as double exactly: float32/integer values are exact in
//     double, ascii text goes through from_chars to the nearest double), optional nx/ny/nz and
//     u/v, s/t, texture_u/texture_v or texture_s/texture_t (a PLY property is present for every
//     vertex by construction, so these are kept whenever all components are declared).
//   - face: the "vertex_indices" (or "vertex_index") list; every face row becomes one face of
//     FaceList, 0-, 1- and 2-corner ones included, so face f of the file is face f of the list (the
//     importer counts 1- and 2-corner faces as skipped points and lines).
//   - tristrips: the "vertex_indices" list, -1 restarting a strip (for a uint32 index type also
//     0xFFFFFFFF, which is how -1 arrives from writers that declare uint). Triangle k of a strip,
//     counted from the strip start, is (a,b,c) for even k and (b,a,c) for odd k, where a,b,c are the
//     strip's corners k,k+1,k+2; triangles with a repeated index are kept (the converter flags
//     them). Each strip triangle becomes one 3-corner face, after the faces of earlier elements.
//   - every other element and property (colours, confidence, materials, unknown lists) is skipped
//     according to its declared type.
//
// Bounds: every element's declared count is checked against the bytes left before anything is
// reserved (binary: the fixed bytes per row; ascii: at least one byte per value), list counts against
// the bytes left, vertex indices against the declared vertex count (the vertex element may come after
// the faces). Bytes after the last element are an error (a different count or type than the header
// declares would otherwise go unnoticed), except trailing whitespace and NUL padding, which some
// writers append.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <string_view>

#include "import/import.h"
#include "import/text_scan.h"
#include "large_buffer.h"

namespace ivm {
namespace {

enum class Type { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64, kBad };

Type parseType(std::string_view t) {
    if (t == "char" || t == "int8") return Type::kInt8;
    if (t == "uchar" || t == "uint8") return Type::kUint8;
    if (t == "short" || t == "int16") return Type::kInt16;
    if (t == "ushort" || t == "uint16") return Type::kUint16;
    if (t == "int" || t == "int32") return Type::kInt32;
    if (t == "uint" || t == "uint32") return Type::kUint32;
    if (t == "float" || t == "float32") return Type::kFloat32;
    if (t == "double" || t == "float64") return Type::kFloat64;
    return Type::kBad;
}

size_t typeSize(Type t) {
    switch (t) {
        case Type::kInt8: case Type::kUint8: return 1;
        case Type::kInt16: case Type::kUint16: return 2;
        case Type::kFloat64: return 8;
        default: return 4;
    }
}

bool isInteger(Type t) { return t != Type::kFloat32 && t != Type::kFloat64; }

// What a vertex property is used for.
enum Role { kNone = -1, kX, kY, kZ, kNx, kNy, kNz, kU, kV, kRoles };

struct Property {
    std::string name;
    Type type = Type::kBad;
    bool list = false;
    Type count_type = Type::kBad;
    int role = kNone;
};

struct Element {
    std::string name;
    uint64_t count = 0;
    std::vector<Property> properties;
    uint64_t min_row_bytes = 0;  // binary: fixed bytes plus list counts; ascii: one per value
    int indices = -1;            // face/tristrips: the index list property
};

inline bool blank(char c) { return c == ' ' || c == '\t' || c == '\f' || c == '\v'; }
inline bool space(char c) { return blank(c) || c == '\r' || c == '\n'; }

std::string_view word(std::string_view* s) { return nextToken(s, blank); }

bool nativeBigEndian() {
    const uint16_t one = 1;
    uint8_t first;
    std::memcpy(&first, &one, 1);
    return first == 0;
}

// double to float without the undefined behaviour of an out-of-range conversion (ascii "1e300").
float toFloat(double v) {
    if (v > std::numeric_limits<float>::max()) return std::numeric_limits<float>::infinity();
    if (v < -std::numeric_limits<float>::max()) return -std::numeric_limits<float>::infinity();
    return static_cast<float>(v);
}

template <typename T>
T load(const uint8_t* p, bool swap) {
    uint8_t b[sizeof(T)];
    std::memcpy(b, p, sizeof(T));
    if (swap) std::reverse(b, b + sizeof(T));
    T v;
    std::memcpy(&v, b, sizeof(T));
    return v;
}

// The data section, read value by value; binary or ascii behind one interface.
class Data {
public:
    Data(const char* begin, const char* end, bool ascii, bool big_endian)
        : p_(begin), end_(end), ascii_(ascii), swap_(big_endian != nativeBigEndian()) {}

    uint64_t left() const { return static_cast<uint64_t>(end_ - p_); }

    // A value as a double (integers exactly). false: the data ended, or (ascii) the token is no number.
    bool real(Type t, double* out) {
        if (ascii_) {
            std::string_view tok;
            if (!token(&tok)) return false;
            if (!tok.empty() && tok[0] == '+') tok.remove_prefix(1);
            const auto r = std::from_chars(tok.data(), tok.data() + tok.size(), *out);
            if (r.ec == std::errc::result_out_of_range && r.ptr == tok.data() + tok.size()) {
                const size_t e = tok.find_first_of("eE");
                const bool tiny = e != std::string_view::npos && tok.find('-', e) != std::string_view::npos;
                const bool neg = tok[0] == '-';
                *out = tiny ? (neg ? -0.0 : 0.0) : (neg ? -HUGE_VAL : HUGE_VAL);
                return true;
            }
            if (r.ec != std::errc() || r.ptr != tok.data() + tok.size()) return bad(tok);
            (void)t;  // ascii keeps the digits as written, whatever the declared type (double is the point)
            return true;
        }
        const size_t n = typeSize(t);
        if (left() < n) return false;
        const uint8_t* b = reinterpret_cast<const uint8_t*>(p_);
        p_ += n;
        switch (t) {
            case Type::kInt8: *out = static_cast<int8_t>(b[0]); break;
            case Type::kUint8: *out = b[0]; break;
            case Type::kInt16: *out = load<int16_t>(b, swap_); break;
            case Type::kUint16: *out = load<uint16_t>(b, swap_); break;
            case Type::kInt32: *out = load<int32_t>(b, swap_); break;
            case Type::kUint32: *out = load<uint32_t>(b, swap_); break;
            case Type::kFloat32: *out = load<float>(b, swap_); break;
            default: *out = load<double>(b, swap_); break;
        }
        return true;
    }

    // An integer value of an integer type. false: the data ended, or the value is no integer.
    bool integer(Type t, int64_t* out) {
        if (ascii_) {
            std::string_view tok;
            if (!token(&tok)) return false;
            if (!tok.empty() && tok[0] == '+') tok.remove_prefix(1);
            const auto r = std::from_chars(tok.data(), tok.data() + tok.size(), *out);
            if (r.ec == std::errc() && r.ptr == tok.data() + tok.size()) return true;
            // "3.0" where an integer is declared: accepted when it is one.
            double d;
            const auto rd = std::from_chars(tok.data(), tok.data() + tok.size(), d);
            if (rd.ec == std::errc() && rd.ptr == tok.data() + tok.size() && std::trunc(d) == d && std::fabs(d) < 9e15) {
                *out = static_cast<int64_t>(d);
                return true;
            }
            integer_wanted_ = true;
            return bad(tok);
        }
        double d;
        if (!real(t, &d)) return false;
        *out = static_cast<int64_t>(d);  // every integer type up to 32 bits is exact in double
        return true;
    }

    bool skip(Type t) {
        if (ascii_) {
            std::string_view tok;
            return token(&tok);
        }
        const size_t n = typeSize(t);
        if (left() < n) return false;
        p_ += n;
        return true;
    }

    // Binary: whole lists of fixed-size values skipped at once.
    bool skipMany(Type t, uint64_t count) {
        if (ascii_) {
            for (uint64_t i = 0; i < count; ++i)
                if (!skip(t)) return false;
            return true;
        }
        if (count > left() / typeSize(t)) return false;
        p_ += count * typeSize(t);
        return true;
    }

    // What follows the last element, once whitespace and NUL padding are set aside.
    uint64_t garbage() const {
        const char* q = p_;
        while (q < end_ && (space(*q) || *q == '\0')) ++q;
        return q < end_ ? static_cast<uint64_t>(end_ - q) : 0;
    }

    bool badToken() const { return !bad_token_.empty(); }
    const std::string& badTokenText() const { return bad_token_; }
    bool integerWanted() const { return integer_wanted_; }

private:
    bool token(std::string_view* t) {
        while (p_ < end_ && space(*p_)) ++p_;
        if (p_ >= end_) return false;
        const char* b = p_;
        while (p_ < end_ && !space(*p_)) ++p_;
        *t = std::string_view(b, p_ - b);
        return true;
    }
    bool bad(std::string_view tok) {
        bad_token_.assign(tok.data(), std::min<size_t>(tok.size(), 40));
        return false;
    }

    const char* p_;
    const char* end_;
    bool ascii_;
    bool swap_;
    std::string bad_token_;
    bool integer_wanted_ = false;
};

}  // namespace

bool readPly(const std::string& bytes, SourceMesh* mesh, FaceList* faces, std::string* error) {
    const auto fail = [&](const std::string& why) {
        *error = "PLY " + why;
        return false;
    };
    const char* const begin = bytes.data();
    const char* const end = begin + bytes.size();

    // ---- Header. The first line's end (LF, CR LF or CR) is the style of every line.
    if (bytes.size() < 4 || bytes.compare(0, 3, "ply") != 0) return fail("file does not start with 'ply'");
    std::string_view eol;
    {
        size_t i = 3;
        while (i < bytes.size() && blank(bytes[i])) ++i;
        if (bytes.compare(i, 2, "\r\n") == 0) eol = "\r\n";
        else if (i < bytes.size() && bytes[i] == '\n') eol = "\n";
        else if (i < bytes.size() && bytes[i] == '\r') eol = "\r";
        else return fail("header: the first line is not 'ply'");
    }
    enum class Format { kNone, kAscii, kLittle, kBig } format = Format::kNone;
    std::vector<Element> elements;
    const char* p = begin;
    const char* data = nullptr;
    uint64_t line_number = 0;
    while (p < end) {
        ++line_number;
        // A line ends at the header's own line end; a stray LF or CR inside a line (mixed styles)
        // ends it too, so a CR-only header is not read as one long line and LF headers with a CR
        // before end_header still work.
        const char* e = p;
        while (e < end && *e != '\n' && *e != '\r') ++e;
        std::string_view line(p, e - p);
        const char* next = e;
        if (next < end) {
            // CR-only headers: a CR is the whole line end (binary data may start with 0x0A); else CR LF
            // or a lone LF or CR.
            if (eol != "\r" && *next == '\r' && next + 1 < end && next[1] == '\n') next += 2;
            else ++next;
        }
        p = next;
        std::string_view rest = line;
        const std::string_view key = word(&rest);
        const auto bad = [&](const std::string& why) {
            return fail("header line " + std::to_string(line_number) + " (" + std::string(line.substr(0, 80)) + "): " + why);
        };
        if (line_number == 1) {
            if (key != "ply" || !word(&rest).empty()) return bad("not 'ply'");
            continue;
        }
        if (key.empty() || key == "comment" || key == "obj_info") continue;
        if (key == "end_header") {
            if (!word(&rest).empty()) return bad("text after end_header");
            data = p;
            break;
        }
        if (key == "format") {
            if (format != Format::kNone) return bad("a second format line");
            const std::string_view kind = word(&rest);
            if (kind == "ascii") format = Format::kAscii;
            else if (kind == "binary_little_endian") format = Format::kLittle;
            else if (kind == "binary_big_endian") format = Format::kBig;
            else return bad("unknown format");
            continue;
        }
        if (key == "element") {
            Element el;
            el.name = std::string(word(&rest));
            const std::string_view count = word(&rest);
            const auto r = std::from_chars(count.data(), count.data() + count.size(), el.count);
            if (el.name.empty() || count.empty() || r.ec != std::errc() || r.ptr != count.data() + count.size() ||
                !word(&rest).empty())
                return bad("expected 'element <name> <count>'");
            for (const Element& other : elements)
                if (other.name == el.name && (el.name == "vertex" || el.name == "face" || el.name == "tristrips"))
                    return bad("a second '" + el.name + "' element");
            elements.push_back(std::move(el));
            continue;
        }
        if (key == "property") {
            if (elements.empty()) return bad("a property before any element");
            Property prop;
            std::string_view type = word(&rest);
            if (type == "list") {
                prop.list = true;
                prop.count_type = parseType(word(&rest));
                if (prop.count_type == Type::kBad || !isInteger(prop.count_type)) return bad("list count type must be an integer type");
                type = word(&rest);
            }
            prop.type = parseType(type);
            if (prop.type == Type::kBad) return bad("unknown type '" + std::string(type) + "'");
            prop.name = std::string(word(&rest));
            if (prop.name.empty() || !word(&rest).empty()) return bad("expected 'property <type> <name>'");
            elements.back().properties.push_back(std::move(prop));
            continue;
        }
        // Any other line is taken for a comment without its keyword (Blender 2.47 writes "Created by
        // Blender3D ..."); a damaged element or property line then shows as a layout that does not fit
        // the data (ends early, or bytes left over).
    }
    if (!data) return fail("header has no end_header line (truncated, or not a PLY file)");
    if (format == Format::kNone) return fail("header has no format line");
    const bool ascii = format == Format::kAscii;

    // ---- Layout: roles of the vertex properties, index lists, minimum bytes per row.
    uint64_t vertex_count = 0;
    bool have_vertex = false;
    bool have_normals = false, have_texcoords = false;
    for (Element& el : elements) {
        for (size_t i = 0; i < el.properties.size(); ++i) {
            const Property& pr = el.properties[i];
            el.min_row_bytes += ascii ? 1 : (pr.list ? typeSize(pr.count_type) : typeSize(pr.type));
        }
        if (el.name == "vertex") {
            have_vertex = true;
            vertex_count = el.count;
            if (el.count > std::numeric_limits<uint32_t>::max())
                return fail("vertex element claims " + std::to_string(el.count) + " vertices, more than 32-bit indices address");
            static const char* const kNames[kRoles][4] = {
                {"x", nullptr}, {"y", nullptr}, {"z", nullptr}, {"nx", nullptr}, {"ny", nullptr}, {"nz", nullptr},
                {"u", "s", "texture_u", "texture_s"}, {"v", "t", "texture_v", "texture_t"}};
            int found[kRoles];
            std::fill(found, found + kRoles, -1);
            for (size_t i = 0; i < el.properties.size(); ++i) {
                Property& pr = el.properties[i];
                if (pr.list) continue;
                for (int r = 0; r < kRoles && pr.role == kNone; ++r)
                    for (const char* n : kNames[r])
                        if (n && pr.name == n && found[r] < 0) {
                            found[r] = static_cast<int>(i);
                            pr.role = r;
                            break;
                        }
            }
            if ((found[kX] < 0 || found[kY] < 0 || found[kZ] < 0) && el.count > 0)
                return fail("vertex element lacks an x, y or z property");
            have_normals = found[kNx] >= 0 && found[kNy] >= 0 && found[kNz] >= 0;
            have_texcoords = found[kU] >= 0 && found[kV] >= 0;
            if (!have_normals)
                for (int r : {kNx, kNy, kNz})
                    if (found[r] >= 0) el.properties[found[r]].role = kNone;
            if (!have_texcoords)
                for (int r : {kU, kV})
                    if (found[r] >= 0) el.properties[found[r]].role = kNone;
        } else if (el.name == "face" || el.name == "tristrips") {
            for (size_t i = 0; i < el.properties.size(); ++i) {
                const Property& pr = el.properties[i];
                if (pr.list && (pr.name == "vertex_indices" || (el.name == "face" && pr.name == "vertex_index"))) {
                    el.indices = static_cast<int>(i);
                    break;
                }
            }
            if (el.indices < 0 && el.count > 0) return fail(el.name + " element has no vertex_indices list");
            if (el.indices >= 0 && !isInteger(el.properties[el.indices].type))
                return fail(el.name + " vertex_indices must have an integer type");
        }
    }

    // ---- Data.
    Data in(data, end, ascii, format == Format::kBig);
    const char* const format_name = ascii ? "ascii" : format == Format::kLittle ? "binary_little_endian" : "binary_big_endian";
    std::vector<uint32_t> polygon;
    for (const Element& el : elements) {
        const auto ended = [&](uint64_t row) {
            if (in.badToken())
                return fail(el.name + " " + std::to_string(row) + " holds '" + in.badTokenText() + "' where " +
                            (in.integerWanted() ? "an integer" : "a number") + " is declared");
            return fail("data ends early in " + el.name + " " + std::to_string(row) + " of " + std::to_string(el.count) + " (" +
                        format_name + ")");
        };
        // A declared count the remaining bytes cannot hold fails here, before anything is reserved.
        if (el.min_row_bytes > 0 && el.count > in.left() / el.min_row_bytes)
            return fail("header claims " + std::to_string(el.count) + " " + el.name + " elements, more than the " +
                        std::to_string(in.left()) + " bytes of data can hold");
        if (el.properties.empty()) continue;  // rows of nothing
        const bool vertex = el.name == "vertex";
        const bool face = el.name == "face";
        const bool strips = el.name == "tristrips";
        if (vertex) {
            reserveLarge(&mesh->positions, 3 * el.count);
            if (have_normals) reserveLarge(&mesh->normals, 3 * el.count);
            if (have_texcoords) reserveLarge(&mesh->texcoords, 2 * el.count);
        } else if (face) {
            const uint64_t cap = 1u << 24;
            reserveLarge(&faces->offsets, faces->offsets.size() + std::min(el.count, cap));
            reserveLarge(&faces->corners, faces->corners.size() + 3 * std::min(el.count, cap));
        }
        for (uint64_t row = 0; row < el.count; ++row) {
            double value[kRoles] = {0, 0, 0, 0, 0, 0, 0, 0};
            for (size_t i = 0; i < el.properties.size(); ++i) {
                const Property& pr = el.properties[i];
                if (!pr.list) {
                    if (vertex && pr.role != kNone) {
                        if (!in.real(pr.type, &value[pr.role])) return ended(row);
                    } else if (!in.skip(pr.type)) {
                        return ended(row);
                    }
                    continue;
                }
                int64_t count;
                if (!in.integer(pr.count_type, &count)) return ended(row);
                if (count < 0) return fail(el.name + " " + std::to_string(row) + " has a list of negative length " + std::to_string(count));
                // Each value takes at least one byte (ascii) or its size (binary).
                if (static_cast<uint64_t>(count) > in.left() / (ascii ? 1 : typeSize(pr.type))) return ended(row);
                if (static_cast<int>(i) != el.indices) {
                    if (!in.skipMany(pr.type, static_cast<uint64_t>(count))) return ended(row);
                    continue;
                }
                polygon.clear();
                for (int64_t k = 0; k < count; ++k) {
                    int64_t v;
                    if (!in.integer(pr.type, &v)) return ended(row);
                    const bool restart = strips && (v == -1 || (pr.type == Type::kUint32 && v == 0xFFFFFFFFll));
                    if (restart) {
                        polygon.push_back(UINT32_MAX);
                        continue;
                    }
                    if (v < 0 || static_cast<uint64_t>(v) >= vertex_count)
                        return fail(el.name + " " + std::to_string(row) + " uses vertex index " + std::to_string(v) + ", but the file has " +
                                    std::to_string(vertex_count) + (have_vertex ? " vertices" : " vertices (no vertex element)"));
                    polygon.push_back(static_cast<uint32_t>(v));
                }
                const uint64_t room = std::numeric_limits<uint32_t>::max() - faces->corners.size();
                if (face) {
                    if (polygon.size() > room) return fail("faces have more corners than 32-bit offsets address");
                    faces->corners.insert(faces->corners.end(), polygon.begin(), polygon.end());
                    faces->offsets.push_back(static_cast<uint32_t>(faces->corners.size()));
                    continue;
                }
                // Strips: triangle k from corners k, k+1, k+2 of the strip, every other one flipped.
                if (3 * static_cast<uint64_t>(polygon.size()) > room) return fail("tristrips expand to more corners than 32-bit offsets address");
                size_t start = 0;
                while (start < polygon.size()) {
                    size_t stop = start;
                    while (stop < polygon.size() && polygon[stop] != UINT32_MAX) ++stop;
                    for (size_t k = 0; start + k + 2 < stop; ++k) {
                        const uint32_t a = polygon[start + k], b = polygon[start + k + 1], c = polygon[start + k + 2];
                        if (k % 2 == 0) faces->corners.insert(faces->corners.end(), {a, b, c});
                        else faces->corners.insert(faces->corners.end(), {b, a, c});
                        faces->offsets.push_back(static_cast<uint32_t>(faces->corners.size()));
                    }
                    start = stop + 1;
                }
            }
            if (vertex) {
                mesh->positions.insert(mesh->positions.end(), {value[kX], value[kY], value[kZ]});
                if (have_normals)
                    mesh->normals.insert(mesh->normals.end(), {toFloat(value[kNx]), toFloat(value[kNy]), toFloat(value[kNz])});
                if (have_texcoords)
                    mesh->texcoords.insert(mesh->texcoords.end(), {toFloat(value[kU]), toFloat(value[kV])});
            }
        }
    }
    if (const uint64_t extra = in.garbage(); extra > 0)
        return fail("data has " + std::to_string(extra) + " bytes after the last element (the header does not describe them)");
    return true;
}

}  // namespace ivm
