// STL reader (ascii and binary). Written here because OpenMesh 9's STL reader welds corners and
// then drops every facet two of whose corners welded together: the 56 zero-area facets of
// Spider_binary.stl never arrive (1312 of 1368). Here every facet becomes one face, in file order.
//
// Corners are welded only where their float32 coordinates are bit-identical: that changes no
// position, keeps VPOS small, and lets the clean stage see repeated indices for collapsed facets.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>

#include "import/import.h"
#include "large_buffer.h"

namespace ivm {
namespace {

struct Corner {
    uint32_t bits[3];
    uint32_t index;
};

// Welds bit-identical corners; fills positions and faces (one triangle per facet, in order).
void weld(const std::vector<float>& corners, SourceMesh* mesh, FaceList* faces) {
    const size_t n = corners.size() / 3;
    std::vector<Corner> order(n);
    for (size_t i = 0; i < n; ++i) {
        std::memcpy(order[i].bits, &corners[3 * i], 12);
        order[i].index = static_cast<uint32_t>(i);
    }
    // Sorting by bits, then by index, gives vertices numbered by first use below regardless of sort
    // stability.
    std::sort(order.begin(), order.end(), [](const Corner& a, const Corner& b) {
        if (a.bits[0] != b.bits[0]) return a.bits[0] < b.bits[0];
        if (a.bits[1] != b.bits[1]) return a.bits[1] < b.bits[1];
        if (a.bits[2] != b.bits[2]) return a.bits[2] < b.bits[2];
        return a.index < b.index;
    });
    std::vector<uint32_t> group(n);  // corner -> first corner with the same bits
    for (size_t i = 0; i < n; ++i) {
        const bool same = i > 0 && std::memcmp(order[i].bits, order[i - 1].bits, 12) == 0;
        group[order[i].index] = same ? group[order[i - 1].index] : order[i].index;
    }
    std::vector<uint32_t> vertex_of(n, UINT32_MAX);
    resizeLarge(&faces->corners, n);
    for (size_t i = 0; i < n; ++i) {
        const uint32_t g = group[i];
        if (vertex_of[g] == UINT32_MAX) {
            vertex_of[g] = static_cast<uint32_t>(mesh->positions.size() / 3);
            for (int k = 0; k < 3; ++k) mesh->positions.push_back(corners[3 * i + k]);
        }
        faces->corners[i] = vertex_of[g];
    }
    resizeLarge(&faces->offsets, n / 3 + 1);
    for (size_t f = 0; f <= n / 3; ++f) faces->offsets[f] = static_cast<uint32_t>(3 * f);
}

bool space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }

bool equalsLower(const char* b, const char* e, const char* word) {
    const size_t n = std::strlen(word);
    if (static_cast<size_t>(e - b) != n) return false;
    for (size_t i = 0; i < n; ++i)
        if (std::tolower(static_cast<unsigned char>(b[i])) != word[i]) return false;
    return true;
}

}  // namespace

bool readStl(const std::string& bytes, bool binary, SourceMesh* mesh, FaceList* faces, std::string* error) {
    std::vector<float> corners;
    if (binary) {
        uint32_t count;
        std::memcpy(&count, bytes.data() + 80, 4);
        if (bytes.size() != 84ull + 50ull * count) {
            *error = "binary STL size does not match its facet count";
            return false;
        }
        resizeLarge(&corners, 9ull * count);
        for (uint32_t f = 0; f < count; ++f) std::memcpy(&corners[9ull * f], bytes.data() + 84 + 50ull * f + 12, 36);
    } else {
        // Token stream: only "facet", "vertex" and "endfacet" matter; solid names and normals are
        // skipped. Each facet must have exactly three vertices.
        const char* p = bytes.data();
        const char* end = p + bytes.size();
        uint64_t facet = 0;
        int in_facet = -1;  // vertices seen in the open facet, -1 outside
        const auto next = [&](const char** b, const char** e) {
            while (p < end && space(*p)) ++p;
            *b = p;
            while (p < end && !space(*p)) ++p;
            *e = p;
            return *b < *e;
        };
        const char *b, *e;
        while (next(&b, &e)) {
            if (equalsLower(b, e, "facet")) {
                in_facet = 0;
            } else if (equalsLower(b, e, "vertex")) {
                if (in_facet < 0 || in_facet >= 3) {
                    *error = "ascii STL facet " + std::to_string(facet) + " has more than 3 vertices or a vertex outside a facet";
                    return false;
                }
                for (int k = 0; k < 3; ++k) {
                    if (!next(&b, &e)) {
                        *error = "ascii STL ends inside a vertex";
                        return false;
                    }
                    if (*b == '+') ++b;
                    float v = std::numeric_limits<float>::quiet_NaN();
                    const auto r = std::from_chars(b, e, v);
                    if (r.ec == std::errc::result_out_of_range) v = (*b == '-') ? -HUGE_VALF : HUGE_VALF;
                    else if (r.ec != std::errc() || r.ptr != e) v = std::numeric_limits<float>::quiet_NaN();
                    corners.push_back(v);
                }
                ++in_facet;
            } else if (equalsLower(b, e, "endfacet")) {
                if (in_facet != 3) {
                    *error = "ascii STL facet " + std::to_string(facet) + " has " + std::to_string(std::max(in_facet, 0)) +
                             " vertices, not 3";
                    return false;
                }
                in_facet = -1;
                ++facet;
            }
        }
        if (in_facet >= 0) {
            *error = "ascii STL ends inside facet " + std::to_string(facet);
            return false;
        }
        corners.resize(9 * facet);
    }
    weld(corners, mesh, faces);
    return true;
}

}  // namespace ivm
