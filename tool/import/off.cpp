// OFF reader (Geomview's Object File Format, ascii). Written here rather than taken from OpenMesh
// because OpenMesh 9's OFF reader hands positions over as float32 (add_vertex(Vec3f)): a text file
// with float64 digits (far_origin/planar.off: 758318.60, which float32 rounds by 0.02) lost them
// before any importer saw them. Here coordinates are parsed into doubles, like the OBJ/PLY readers do.
//
// Layout: the keyword [ST][C][N][4][n]OFF (optionally followed by BINARY: binary files, float32 by
// definition, still go to OpenMesh, see import.cpp), for nOFF the dimension (only 3 is a mesh), the
// vertex, face and edge counts (edges unused), then one vertex per line: x y z [w if 4] [nx ny nz if
// N] [colour if C, 3 or 4 numbers or a colour-map index] [s t if ST], then one face per line:
// k v0 .. v(k-1) [colour]. '#' starts a comment anywhere. A record may continue on the next line
// when its line ends before the numbers it needs; what follows them on their line is colour (ignored).
// 4OFF's homogeneous coordinates are divided by w (w = 0 gives infinities: flagged downstream).
//
// Every count is checked against the bytes before anything is allocated for it: a vertex takes at
// least 6 bytes ("0 0 0\n"), a face at least 2 ("0\n"), a corner at least 2 (assimp's
// OutOfMemory.off claims 353,535,235,358 vertices in 309 bytes). Tokens that are not numbers are an
// error (a damaged file), not a silent NaN; "nan" and "inf" are numbers and flag their triangles.
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <string_view>

#include "import/import.h"
#include "large_buffer.h"

namespace ivm {
namespace {

inline bool blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// Whitespace-separated tokens with line ends visible, '#' comments removed.
class Tokens {
public:
    explicit Tokens(const std::string& s) : p_(s.data()), end_(s.data() + s.size()) {}

    // The next token on the current line; empty at its end (the line end is not consumed).
    std::string_view onLine() {
        while (p_ < end_ && blank(*p_)) ++p_;
        if (p_ < end_ && *p_ == '#')
            while (p_ < end_ && *p_ != '\n') ++p_;
        const char* b = p_;
        while (p_ < end_ && !blank(*p_) && *p_ != '\n' && *p_ != '#') ++p_;
        return std::string_view(b, p_ - b);
    }
    // The next token, on this line or a later one; empty at the end of the data.
    std::string_view next() {
        for (;;) {
            const std::string_view t = onLine();
            if (!t.empty() || p_ >= end_) return t;
            ++p_;  // the '\n'
        }
    }
    // Drops the rest of the current line.
    void endLine() {
        while (p_ < end_ && *p_ != '\n') ++p_;
        if (p_ < end_) ++p_;
    }
    uint64_t remaining() const { return static_cast<uint64_t>(end_ - p_); }

private:
    const char* p_;
    const char* end_;
};

// A whole token as a double (a leading '+' allowed; beyond double's range: an infinity of the sign,
// or a zero for an underflow). False when the token is not a number.
bool number(std::string_view t, double* out) {
    std::string_view digits = t;
    if (!digits.empty() && digits[0] == '+') digits.remove_prefix(1);
    if (digits.empty()) return false;
    const auto r = std::from_chars(digits.data(), digits.data() + digits.size(), *out);
    if (r.ptr != digits.data() + digits.size()) return false;
    if (r.ec == std::errc::result_out_of_range) {
        const bool neg = digits[0] == '-';
        const size_t e = digits.find_first_of("eE");
        const bool tiny = e != std::string_view::npos && digits.find('-', e) != std::string_view::npos;
        *out = tiny ? (neg ? -0.0 : 0.0) : (neg ? -HUGE_VAL : HUGE_VAL);
        return true;
    }
    return r.ec == std::errc();
}

bool integer(std::string_view t, int64_t* out) {
    if (!t.empty() && t[0] == '+') t.remove_prefix(1);
    const auto r = std::from_chars(t.data(), t.data() + t.size(), *out);
    return !t.empty() && r.ec == std::errc() && r.ptr == t.data() + t.size();
}

std::string shown(std::string_view t) { return std::string(t.substr(0, 40)); }

}  // namespace

bool offIsBinary(const std::string& bytes) {
    Tokens tokens(bytes);
    const std::string_view keyword = tokens.next();
    return !keyword.empty() && tokens.onLine() == "BINARY";
}

bool readOff(const std::string& bytes, SourceMesh* mesh, FaceList* faces, std::string* error) {
    const auto fail = [&](const std::string& why) {
        *error = why;
        return false;
    };
    Tokens tokens(bytes);
    const std::string_view keyword = tokens.next();
    if (keyword.size() < 3 || keyword.substr(keyword.size() - 3) != "OFF")
        return fail("OFF file does not start with its OFF keyword");
    const std::string_view prefix = keyword.substr(0, keyword.size() - 3);
    const bool has_texcoords = prefix.find("ST") != std::string_view::npos;
    const bool has_colours = prefix.find('C') != std::string_view::npos;
    const bool has_normals = prefix.find('N') != std::string_view::npos;
    const bool homogeneous = prefix.find('4') != std::string_view::npos;
    if (prefix.find('n') != std::string_view::npos) {
        int64_t dimension = 0;
        const std::string_view t = tokens.next();
        if (!integer(t, &dimension)) return fail("nOFF header lacks its dimension");
        if (dimension != 3)
            return fail("nOFF file of dimension " + std::to_string(dimension) + ": not a 3D mesh");
    }
    int64_t counts[3];
    for (int64_t& c : counts)
        if (!integer(tokens.next(), &c) || c < 0) return fail("OFF header lacks its vertex, face and edge counts");
    const uint64_t size = bytes.size();
    const uint64_t vertex_count = static_cast<uint64_t>(counts[0]), face_count = static_cast<uint64_t>(counts[1]);
    const auto tooMany = [&](const char* what, uint64_t count) {
        return fail("OFF header claims " + std::to_string(count) + " " + what + ", more than the " +
                    std::to_string(size) + "-byte file can hold");
    };
    if (vertex_count > size / 6) return tooMany("vertices", vertex_count);
    if (face_count > size / 2) return tooMany("faces", face_count);
    if (vertex_count > std::numeric_limits<uint32_t>::max()) return tooMany("vertices", vertex_count);
    tokens.endLine();

    // Per vertex: the numbers it must have; colour (and, after it, texture coordinates) follow on
    // the same line.
    const size_t position_numbers = homogeneous ? 4 : 3;
    const size_t required = position_numbers + (has_normals ? 3 : 0) + (has_texcoords && !has_colours ? 2 : 0);
    reserveLarge(&mesh->positions, 3 * vertex_count);
    if (has_normals) reserveLarge(&mesh->normals, 3 * vertex_count);
    bool texcoords_ok = has_texcoords;
    if (has_texcoords) reserveLarge(&mesh->texcoords, 2 * vertex_count);
    std::vector<double> values;
    for (uint64_t v = 0; v < vertex_count; ++v) {
        values.clear();
        while (values.size() < required) {
            const std::string_view t = values.empty() ? tokens.next() : tokens.onLine();
            if (t.empty()) {
                if (tokens.remaining() == 0)
                    return fail("OFF data ends early: vertex " + std::to_string(v) + " of " + std::to_string(vertex_count));
                tokens.endLine();  // the record continues on the next line
                continue;
            }
            double x;
            if (!number(t, &x)) return fail("OFF vertex " + std::to_string(v) + " holds a token that is not a number: '" + shown(t) + "'");
            values.push_back(x);
        }
        // The rest of the line: colour and texture coordinates, where the keyword announced them.
        for (std::string_view t = tokens.onLine(); !t.empty(); t = tokens.onLine()) {
            double x;
            if (!number(t, &x)) return fail("OFF vertex " + std::to_string(v) + " holds a token that is not a number: '" + shown(t) + "'");
            values.push_back(x);
        }
        tokens.endLine();
        const double w = homogeneous ? values[3] : 1.0;
        for (int j = 0; j < 3; ++j) mesh->positions.push_back(homogeneous ? values[j] / w : values[j]);
        if (has_normals)
            for (int j = 0; j < 3; ++j) mesh->normals.push_back(static_cast<float>(values[position_numbers + j]));
        if (texcoords_ok) {
            // Without colour they come right after the normals; with colour (3 or 4 numbers, or one
            // index) they are the line's last two.
            const size_t at = has_colours ? values.size() - 2 : position_numbers + (has_normals ? 3 : 0);
            if (has_colours && values.size() < required + 2 + 1) {
                texcoords_ok = false;  // no room for a colour and two coordinates: not usable
                mesh->texcoords.clear();
            } else {
                for (int j = 0; j < 2; ++j) mesh->texcoords.push_back(static_cast<float>(values[at + j]));
            }
        }
    }

    reserveLarge(&faces->corners, 3 * face_count);
    reserveLarge(&faces->offsets, face_count + 1);
    for (uint64_t f = 0; f < face_count; ++f) {
        const std::string_view t = tokens.next();
        if (t.empty()) return fail("OFF data ends early: face " + std::to_string(f) + " of " + std::to_string(face_count));
        int64_t corners;
        if (!integer(t, &corners) || corners < 0)
            return fail("OFF face " + std::to_string(f) + " starts with '" + shown(t) + "', not a corner count");
        if (static_cast<uint64_t>(corners) > tokens.remaining() / 2)
            return fail("OFF face " + std::to_string(f) + " claims " + std::to_string(corners) +
                        " corners, more than the rest of the file can hold");
        for (int64_t k = 0; k < corners; ++k) {
            const std::string_view c = tokens.next();
            if (c.empty()) return fail("OFF data ends early: face " + std::to_string(f) + " of " + std::to_string(face_count));
            int64_t index;
            if (!integer(c, &index))
                return fail("OFF face " + std::to_string(f) + " holds a vertex index that is not an integer: '" + shown(c) + "'");
            if (index < 0 || static_cast<uint64_t>(index) >= vertex_count)
                return fail("OFF face " + std::to_string(f) + " uses vertex index " + std::to_string(index) +
                            ", outside the " + std::to_string(vertex_count) + " vertices read");
            faces->corners.push_back(static_cast<uint32_t>(index));
        }
        if (faces->corners.size() > std::numeric_limits<uint32_t>::max()) return fail("OFF file has too many face corners");
        faces->offsets.push_back(static_cast<uint32_t>(faces->corners.size()));
        tokens.endLine();  // a face colour, if any
    }
    return true;
}

}  // namespace ivm
