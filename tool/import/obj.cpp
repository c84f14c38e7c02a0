// Wavefront OBJ reader. Written here rather than taken from OpenMesh because OpenMesh 9's OBJ reader
// removes repeated vertices from a face before handing it over (a 66-corner polygon with a slit
// arrives with 64 corners) and skips vertices whose coordinates do not parse (inf, nan), shifting
// every later index. Here each face is kept exactly as written.
//
// What is read: v (x y z, an optional w is ignored), vn, vt, f (v, v/vt, v//vn, v/vt/vn; negative
// indices are relative), l and p (counted as skipped lines/points), '\' line continuation. Other
// statements (materials, groups, smoothing, free-form geometry) do not change the triangles and
// are ignored. A coordinate that is not a number ("3.1+e2") becomes NaN: the vertex is kept, so
// indices stay right, and the triangles using it are flagged non-finite downstream.
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>

#include "import/import.h"
#include "import/text_scan.h"

namespace ivm {
namespace {

inline bool blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// One logical line at a time, joining '\'-continued physical lines.
class LineReader {
public:
    explicit LineReader(const std::string& s) : p_(s.data()), end_(s.data() + s.size()) {}
    bool next(std::string_view* line) {
        joined_.clear();
        bool continued = false;
        while (p_ < end_) {
            ++number_;
            const char* e = static_cast<const char*>(std::memchr(p_, '\n', end_ - p_));
            if (!e) e = end_;
            const char* stop = e;
            while (stop > p_ && (stop[-1] == '\r' || blank(stop[-1]))) --stop;
            const bool more = stop > p_ && stop[-1] == '\\';
            if (!more && !continued) {
                *line = std::string_view(p_, stop - p_);
                p_ = e < end_ ? e + 1 : end_;
                return true;
            }
            joined_.append(p_, more ? stop - 1 : stop);
            joined_.push_back(' ');
            p_ = e < end_ ? e + 1 : end_;
            continued = true;
            if (!more) break;
        }
        if (!continued) return false;
        *line = joined_;
        return true;
    }
    uint64_t number() const { return number_; }

private:
    const char* p_;
    const char* end_;
    std::string joined_;
    uint64_t number_ = 0;
};

// Splits off the next whitespace-separated token.
std::string_view token(std::string_view* s) { return nextToken(s, blank); }

// A whole token as a number; NaN when the token is not one (from_chars takes no leading '+').
double number(std::string_view t) {
    if (!t.empty() && t[0] == '+') t.remove_prefix(1);
    double v = std::numeric_limits<double>::quiet_NaN();
    const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
    if (r.ec == std::errc::result_out_of_range) {
        // Beyond double's range: keep the sign and the magnitude class rather than failing.
        const bool neg = !t.empty() && t[0] == '-';
        const bool tiny = t.find_first_of("eE") != std::string_view::npos &&
                          t.find('-', t.find_first_of("eE")) != std::string_view::npos;
        return tiny ? (neg ? -0.0 : 0.0) : (neg ? -HUGE_VAL : HUGE_VAL);
    }
    if (r.ec != std::errc() || r.ptr != t.data() + t.size()) return std::numeric_limits<double>::quiet_NaN();
    return v;
}

bool integer(std::string_view t, int64_t* out) {
    if (!t.empty() && t[0] == '+') t.remove_prefix(1);
    const auto r = std::from_chars(t.data(), t.data() + t.size(), *out);
    return r.ec == std::errc() && r.ptr == t.data() + t.size();
}

// One attribute per vertex, from per-corner references. A vertex whose corners disagree makes the
// whole attribute unusable (we do not split vertices), so it is then dropped.
struct CornerAttribute {
    std::vector<int64_t> of_vertex;  // attribute index per vertex, -1 none
    bool conflict = false;
    void set(size_t v, int64_t a) {
        if (of_vertex.size() <= v) of_vertex.resize(v + 1, -1);
        if (of_vertex[v] >= 0 && of_vertex[v] != a) conflict = true;
        of_vertex[v] = a;
    }
};

}  // namespace

bool readObj(const std::string& bytes, SourceMesh* mesh, FaceList* faces, std::string* error) {
    std::vector<float> vn, vt;
    CornerAttribute normal_of, texcoord_of;
    LineReader lines(bytes);
    std::string_view line;
    std::vector<int64_t> corner, corner_vt, corner_vn;
    const auto fail = [&](const std::string& why) {
        *error = "OBJ line " + std::to_string(lines.number()) + ": " + why;
        return false;
    };
    while (lines.next(&line)) {
        std::string_view rest = line;
        const std::string_view key = token(&rest);
        if (key.empty() || key[0] == '#') continue;
        if (key == "v") {
            for (int k = 0; k < 3; ++k) {
                const std::string_view t = token(&rest);
                if (t.empty()) return fail("a vertex needs three coordinates");
                mesh->positions.push_back(number(t));
            }
        } else if (key == "vn" || key == "vt") {
            std::vector<float>& dst = key == "vn" ? vn : vt;
            const int want = key == "vn" ? 3 : 2;
            for (int k = 0; k < want; ++k) {
                const std::string_view t = token(&rest);
                dst.push_back(t.empty() ? 0.f : static_cast<float>(number(t)));
            }
        } else if (key == "f" || key == "l" || key == "p") {
            corner.clear();
            corner_vt.clear();
            corner_vn.clear();
            const int64_t nv = static_cast<int64_t>(mesh->positions.size() / 3);
            for (std::string_view t = token(&rest); !t.empty(); t = token(&rest)) {
                int64_t idx[3] = {0, 0, 0};
                for (int part = 0; part < 3 && !t.empty(); ++part) {
                    const size_t slash = t.find('/');
                    const std::string_view s = t.substr(0, slash);
                    if (!s.empty() && !integer(s, &idx[part])) return fail("bad index '" + std::string(s) + "'");
                    if (part == 0 && s.empty()) return fail("a face corner has no vertex index");
                    if (slash == std::string_view::npos) break;
                    t.remove_prefix(slash + 1);
                }
                if (idx[0] == 0) return fail("vertex index 0 (OBJ indices start at 1)");
                // Negative indices count back from the vertices read so far.
                const int64_t v = idx[0] < 0 ? nv + idx[0] : idx[0] - 1;
                if (v < 0) return fail("vertex index " + std::to_string(idx[0]) + " refers before the first vertex");
                corner.push_back(v);
                const int64_t nt = static_cast<int64_t>(vt.size() / 2), nn = static_cast<int64_t>(vn.size() / 3);
                corner_vt.push_back(idx[1] < 0 ? nt + idx[1] : idx[1] - 1);
                corner_vn.push_back(idx[2] < 0 ? nn + idx[2] : idx[2] - 1);
            }
            if (key == "l") {
                if (corner.size() >= 2) mesh->skipped_lines += corner.size() - 1;
                continue;
            }
            if (key == "p" || corner.size() == 1) {
                mesh->skipped_points += corner.size();
                continue;
            }
            if (corner.size() == 2) {
                ++mesh->skipped_lines;
                continue;
            }
            if (corner.empty()) continue;  // a bare "f": nothing to skip or keep
            for (size_t i = 0; i < corner.size(); ++i) {
                if (corner[i] > std::numeric_limits<uint32_t>::max() - 1) return fail("vertex index too large");
                faces->corners.push_back(static_cast<uint32_t>(corner[i]));
                if (corner_vn[i] >= 0) normal_of.set(corner[i], corner_vn[i]);
                if (corner_vt[i] >= 0) texcoord_of.set(corner[i], corner_vt[i]);
            }
            faces->offsets.push_back(static_cast<uint32_t>(faces->corners.size()));
        }
        // Everything else (o, g, s, usemtl, mtllib, free-form statements) leaves the triangles alone.
    }
    // Positive indices may refer to vertices defined after the face; check them against the total.
    const size_t vertex_count = mesh->positions.size() / 3;
    for (size_t f = 0; f < faces->faceCount(); ++f)
        for (uint32_t c = faces->offsets[f]; c < faces->offsets[f + 1]; ++c)
            if (faces->corners[c] >= vertex_count) {
                *error = "OBJ face " + std::to_string(f) + " uses vertex " + std::to_string(faces->corners[c] + 1ull) +
                         ", but the file has " + std::to_string(vertex_count) + " vertices";
                return false;
            }
    // Per-vertex attributes, when every vertex used by a face has exactly one.
    const auto resolve = [&](const CornerAttribute& a, const std::vector<float>& values, int width,
                             std::vector<float>* out) {
        if (a.conflict || a.of_vertex.empty()) return;
        const size_t count = values.size() / width;
        std::vector<float> r(width * vertex_count, 0.f);
        for (size_t f = 0; f < faces->corners.size(); ++f) {
            const uint32_t v = faces->corners[f];
            const int64_t i = v < a.of_vertex.size() ? a.of_vertex[v] : -1;
            if (i < 0 || static_cast<size_t>(i) >= count) return;
            for (int k = 0; k < width; ++k) r[width * v + k] = values[width * i + k];
        }
        out->swap(r);
    };
    resolve(normal_of, vn, 3, &mesh->normals);
    resolve(texcoord_of, vt, 2, &mesh->texcoords);
    return true;
}

}  // namespace ivm
