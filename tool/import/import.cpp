// importMesh(): the format is sniffed from the bytes, the faces are read exactly as the file gives
// them, and polygons are triangulated here (ear clipping), into a SourceMesh in source order.
//
// Binary OFF ("OFF BINARY") goes through OpenMesh's reader module with a custom importer; its
// values are float32 by definition, so OpenMesh's float32 positions lose nothing there. Why a custom
// importer: OpenMesh's own ImporterT feeds a half-edge mesh, whose add_face refuses non-manifold faces
// ("complex edge") and so silently drops triangles of perfectly traceable meshes (twocubes.obj: 22 of
// 23). A ray tracer needs no topology, so CaptureImporter below subclasses BaseImporter and records
// every face as the reader hands it over: vertex handle lists in file order.
//
// OBJ, STL, PLY and ascii OFF use readers of our own (obj.cpp, stl.cpp, ply.cpp, off.cpp), because
// OpenMesh 9's readers for those change or miss data before any importer sees them: the OFF reader
// rounds positions to float32 (add_vertex(Vec3f)), so float64 digits were lost; the OBJ reader removes repeated
// corners of a face and skips vertices that do not parse (shifting later indices); the STL reader
// welds corners and drops facets that collapse (Spider_binary.stl: 1312 of 1368 arrive); the PLY
// reader knows the "face" element only (a "tristrips" element, e.g. cow.ply, is not read), rounds
// positions to float32 and does not understand CR-only header line ends.
//
// Why the bytes decide the format: files arrive with wrong or missing extensions (".STL" holding
// ascii, binary STL whose 80-byte header starts with "solid", OBJ saved as .txt). sniffFormat looks
// at the content; the extension only breaks ties. OpenMesh is then driven through IOManager's stream
// interface with the sniffed extension, so it never second-guesses the choice.
//
#include "import/import.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <istream>
#include <mutex>
#include <sstream>
#include <streambuf>
#include <string_view>

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include "convert.h"
#include "import/gltf.h"
#include "large_buffer.h"

namespace ivm {
namespace {

using OpenMesh::EdgeHandle;
using OpenMesh::FaceHandle;
using OpenMesh::HalfedgeHandle;
using OpenMesh::VertexHandle;
using OpenMesh::Vec2f;
using OpenMesh::Vec3d;
using OpenMesh::Vec3f;
using OpenMesh::Vec3uc;
using OpenMesh::Vec4f;
using OpenMesh::Vec4uc;

// Faces as the reader gave them, before triangulation, plus the first bad handle seen.
struct CapturedFaces : FaceList {
    bool bad_index = false;  // a face used a handle outside the vertices read so far
    uint64_t bad_face = 0;
    int64_t bad_handle = 0;
};

// Records what the reader reports and nothing else; no topology is built.
class CaptureImporter final : public OpenMesh::IO::BaseImporter {
public:
    CaptureImporter(SourceMesh* mesh, CapturedFaces* faces) : mesh_(mesh), faces_(faces) {}

    VertexHandle add_vertex(const Vec3f& p) override { return push(p[0], p[1], p[2]); }
    VertexHandle add_vertex(const Vec3d& p) override { return push(p[0], p[1], p[2]); }
    VertexHandle add_vertex() override { return push(0, 0, 0); }
    HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return HalfedgeHandle(); }

    FaceHandle add_face(const VHandles& handles) override {
        const uint64_t face = faces_->faceCount();
        for (const VertexHandle& h : handles) {
            if (!h.is_valid() || static_cast<size_t>(h.idx()) >= vertex_count_) {
                if (!faces_->bad_index) {
                    faces_->bad_index = true;
                    faces_->bad_face = face;
                    faces_->bad_handle = h.idx();
                }
                return FaceHandle();
            }
        }
        for (const VertexHandle& h : handles) faces_->corners.push_back(static_cast<uint32_t>(h.idx()));
        faces_->offsets.push_back(static_cast<uint32_t>(faces_->corners.size()));
        return FaceHandle(static_cast<int>(face));
    }
    FaceHandle add_face(HalfedgeHandle) override { return FaceHandle(); }

    void set_normal(VertexHandle v, const Vec3f& n) override { setNormal(v, n[0], n[1], n[2]); }
    void set_normal(VertexHandle v, const Vec3d& n) override {
        setNormal(v, static_cast<float>(n[0]), static_cast<float>(n[1]), static_cast<float>(n[2]));
    }
    void set_texcoord(VertexHandle v, const Vec2f& t) override {
        if (!v.is_valid() || static_cast<size_t>(v.idx()) >= vertex_count_) return;
        if (texcoord_set_.size() < vertex_count_) {
            texcoord_set_.resize(vertex_count_, 0);
            texcoords_.resize(2 * vertex_count_, 0.f);
        }
        texcoords_[2 * v.idx()] = t[0];
        texcoords_[2 * v.idx() + 1] = t[1];
        texcoord_set_[v.idx()] = 1;
    }

    // Everything else a reader may report (colours, status, per-halfedge data) is not traced.
    void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<Vec2f>&) override {}
    void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<Vec3f>&) override {}
    void set_face_texindex(FaceHandle, int) override {}
    void set_point(VertexHandle v, const Vec3f& p) override {
        if (!v.is_valid() || static_cast<size_t>(v.idx()) >= vertex_count_) return;
        for (int k = 0; k < 3; ++k) mesh_->positions[3 * v.idx() + k] = p[k];
    }
    void set_halfedge(VertexHandle, HalfedgeHandle) override {}
    void set_color(VertexHandle, const Vec3uc&) override {}
    void set_color(VertexHandle, const Vec4uc&) override {}
    void set_color(VertexHandle, const Vec3f&) override {}
    void set_color(VertexHandle, const Vec4f&) override {}
    void set_texcoord(VertexHandle, const Vec3f&) override {}
    void set_status(VertexHandle, const OpenMesh::Attributes::StatusInfo&) override {}
    void set_next(HalfedgeHandle, HalfedgeHandle) override {}
    void set_face(HalfedgeHandle, FaceHandle) override {}
    void request_face_texcoords2D() override {}
    void set_texcoord(HalfedgeHandle, const Vec2f&) override {}
    void set_texcoord(HalfedgeHandle, const Vec3f&) override {}
    void set_status(HalfedgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
    void set_color(EdgeHandle, const Vec3uc&) override {}
    void set_color(EdgeHandle, const Vec4uc&) override {}
    void set_color(EdgeHandle, const Vec3f&) override {}
    void set_color(EdgeHandle, const Vec4f&) override {}
    void set_status(EdgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
    void set_normal(FaceHandle, const Vec3f&) override {}
    void set_normal(FaceHandle, const Vec3d&) override {}
    void set_color(FaceHandle, const Vec3uc&) override {}
    void set_color(FaceHandle, const Vec4uc&) override {}
    void set_color(FaceHandle, const Vec3f&) override {}
    void set_color(FaceHandle, const Vec4f&) override {}
    void set_status(FaceHandle, const OpenMesh::Attributes::StatusInfo&) override {}
    void add_texture_information(int, std::string) override {}

    void reserve(unsigned int nv, unsigned int, unsigned int nf) override {
        // Counts come from file headers and may be lies; cap what a header alone can make us allocate.
        const unsigned int cap = 1u << 24;
        mesh_->positions.reserve(3ull * std::min(nv, cap));
        faces_->corners.reserve(3ull * std::min(nf, cap));
        faces_->offsets.reserve(std::min(nf, cap) + 1ull);
    }
    size_t n_vertices() const override { return vertex_count_; }
    size_t n_faces() const override { return faces_->faceCount(); }
    size_t n_edges() const override { return 0; }

    // Per-vertex attributes survive only when every vertex has one: a partial array cannot be stored.
    void finishAttributes() {
        const auto all = [&](const std::vector<uint8_t>& set) {
            return set.size() == vertex_count_ && vertex_count_ > 0 &&
                   std::all_of(set.begin(), set.end(), [](uint8_t s) { return s != 0; });
        };
        if (all(normal_set_)) mesh_->normals.swap(normals_);
        if (all(texcoord_set_)) mesh_->texcoords.swap(texcoords_);
    }

private:
    VertexHandle push(double x, double y, double z) {
        mesh_->positions.push_back(x);
        mesh_->positions.push_back(y);
        mesh_->positions.push_back(z);
        return VertexHandle(static_cast<int>(vertex_count_++));
    }
    void setNormal(VertexHandle v, float x, float y, float z) {
        if (!v.is_valid() || static_cast<size_t>(v.idx()) >= vertex_count_) return;
        if (normal_set_.size() < vertex_count_) {
            normal_set_.resize(vertex_count_, 0);
            normals_.resize(3 * vertex_count_, 0.f);
        }
        normals_[3 * v.idx()] = x;
        normals_[3 * v.idx() + 1] = y;
        normals_[3 * v.idx() + 2] = z;
        normal_set_[v.idx()] = 1;
    }

    SourceMesh* mesh_;
    CapturedFaces* faces_;
    size_t vertex_count_ = 0;
    std::vector<float> normals_, texcoords_;
    std::vector<uint8_t> normal_set_, texcoord_set_;
};

// A read-only istream over bytes in memory, with seeking (the binary readers seek and tell).
class MemoryBuffer final : public std::streambuf {
public:
    MemoryBuffer(const char* data, size_t size) {
        char* p = const_cast<char*>(data);  // the get area is never written through
        setg(p, p, p + size);
    }

protected:
    pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override {
        if (!(which & std::ios_base::in)) return pos_type(off_type(-1));
        char* base = eback();
        off_type target = off;
        if (dir == std::ios_base::cur) target += gptr() - base;
        else if (dir == std::ios_base::end) target += egptr() - base;
        if (target < 0 || target > egptr() - base) return pos_type(off_type(-1));
        setg(base, base + target, egptr());
        return pos_type(target);
    }
    pos_type seekpos(pos_type pos, std::ios_base::openmode which) override {
        return seekoff(off_type(pos), std::ios_base::beg, which);
    }
};

bool startsWith(const uint8_t* p, size_t n, const char* s) {
    const size_t k = std::strlen(s);
    return n >= k && std::memcmp(p, s, k) == 0;
}

bool isSpace(uint8_t c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }

// Text as the mesh text formats are: no NUL and few control bytes in the head.
bool looksLikeText(const uint8_t* p, size_t n) {
    size_t control = 0;
    for (size_t i = 0; i < n; ++i) {
        if (p[i] == 0) return false;
        if (p[i] < 32 && !isSpace(p[i])) ++control;
    }
    return control * 100 <= n;
}

// The first keyword of a text file, skipping blank lines and '#' comments.
std::string firstToken(const uint8_t* p, size_t n) {
    size_t i = 0;
    while (i < n) {
        while (i < n && isSpace(p[i])) ++i;
        if (i < n && p[i] == '#') {
            while (i < n && p[i] != '\n') ++i;
            continue;
        }
        break;
    }
    size_t j = i;
    while (j < n && !isSpace(p[j]) && j - i < 64) ++j;
    return std::string(reinterpret_cast<const char*>(p + i), j - i);
}

// OFF header keywords: [ST][C][N][4][n]OFF, as OpenMesh (and Geomview) accept them.
bool isOffKeyword(const std::string& t) {
    if (t.size() < 3 || t.size() > 10 || t.compare(t.size() - 3, 3, "OFF") != 0) return false;
    for (size_t i = 0; i + 3 < t.size(); ++i)
        if (!std::strchr("STCN4n", t[i])) return false;
    return true;
}

// Counts OBJ keyword lines against other lines in the head; the last line may be cut off.
bool looksLikeObj(const uint8_t* p, size_t n) {
    static const char* const kKeywords[] = {"v",      "vn",    "vt",   "vp",    "f",       "l",      "p",
                                            "o",      "g",     "s",    "usemtl", "mtllib", "cstype", "deg",
                                            "curv",   "surf",  "parm", "end",   "bmat",    "step",   "mg",
                                            "usemap", "maplib", "lod",  "shadow_obj", "trace_obj", "ctech",
                                            "stech",  "curv2", "trim", "hole",  "scrv",    "sp",     "con"};
    size_t known = 0, unknown = 0, i = 0;
    bool vertex = false, face = false;
    while (i < n) {
        size_t e = i;
        while (e < n && p[e] != '\n') ++e;
        size_t s = i;
        while (s < e && isSpace(p[s])) ++s;
        if (s < e && p[s] != '#' && e < n) {
            size_t k = s;
            while (k < e && !isSpace(p[k])) ++k;
            const std::string word(reinterpret_cast<const char*>(p + s), k - s);
            bool hit = false;
            for (const char* kw : kKeywords) hit = hit || word == kw;
            if (hit) ++known; else ++unknown;
            vertex = vertex || word == "v";
            face = face || word == "f";
        }
        i = e + 1;
    }
    return known > 0 && (vertex || face) && known >= 4 * unknown;
}

std::string lowerExtension(const std::string& path) {
    const size_t slash = path.find_last_of('/');
    const size_t dot = path.find_last_of('.');
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return {};
    std::string e = path.substr(dot + 1);
    for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return e;
}

// OpenMesh's readers are singletons with per-read state and report through the global omerr
// stream: one read at a time, process-wide.
std::mutex& openMeshMutex() {
    static std::mutex m;
    return m;
}

// Triangle signed area vector helpers for triangulation (in the projected 2D plane).
inline double cross2(const double* a, const double* b, const double* c) {
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
}

// Point p inside or on the closed triangle (a, b, c), which is counter-clockwise.
inline bool inTriangle(const double* a, const double* b, const double* c, const double* p) {
    return cross2(a, b, p) >= 0 && cross2(b, c, p) >= 0 && cross2(c, a, p) >= 0;
}

}  // namespace

const char* formatName(MeshFormat f) {
    switch (f) {
        case MeshFormat::kObj: return "OBJ";
        case MeshFormat::kOff: return "OFF";
        case MeshFormat::kPly: return "PLY";
        case MeshFormat::kStlAscii: return "STL (ascii)";
        case MeshFormat::kStlBinary: return "STL (binary)";
        case MeshFormat::kGltf: return "glTF";
        case MeshFormat::kGlb: return "glTF (binary)";
        case MeshFormat::kDraco: return "Draco";
        case MeshFormat::kEmpty: return "empty";
        case MeshFormat::kUnknown: break;
    }
    return "unknown";
}

MeshFormat sniffFormat(const uint8_t* p, size_t n, uint64_t file_size, const std::string& ext) {
    if (file_size == 0) return MeshFormat::kEmpty;
    if (startsWith(p, n, "glTF")) return MeshFormat::kGlb;
    if (startsWith(p, n, "DRACO")) return MeshFormat::kDraco;
    if (startsWith(p, n, "ply\n") || startsWith(p, n, "ply\r") || startsWith(p, n, "ply ")) return MeshFormat::kPly;

    // A UTF-8 byte order mark before text formats (editors on Windows write one) is not content.
    if (n >= 3 && p[0] == 0xEF && p[1] == 0xBB && p[2] == 0xBF) {
        p += 3;
        n -= 3;
    }
    const bool text = looksLikeText(p, n);
    const std::string token = firstToken(p, n);
    // Binary STL: an 80-byte header, a uint32 count, 50 bytes per facet. The header may begin with
    // "solid", so a size match wins over the keyword unless the head is text (an ascii STL whose
    // size happens to fit 84 + 50n).
    bool binary_stl_size = false;
    if (file_size >= 84 && n >= 84) {
        uint32_t facets;
        std::memcpy(&facets, p + 80, 4);
        binary_stl_size = file_size == 84ull + 50ull * facets;
    }
    if (token == "solid" && text) return MeshFormat::kStlAscii;
    if (binary_stl_size) return MeshFormat::kStlBinary;
    if (!text) return MeshFormat::kUnknown;

    if (isOffKeyword(token)) return MeshFormat::kOff;
    if (!token.empty() && token[0] == '{' && std::string(reinterpret_cast<const char*>(p), n).find("\"asset\"") != std::string::npos)
        return MeshFormat::kGltf;
    if (looksLikeObj(p, n)) return MeshFormat::kObj;
    // Text the bytes do not settle (comments only, an unusual first line): the extension decides.
    // (Not OFF or PLY: their keyword is mandatory, and OpenMesh's readers hang on text without it.)
    if (ext == "obj") return MeshFormat::kObj;
    if (ext == "stl") return MeshFormat::kStlAscii;
    if (ext == "gltf") return MeshFormat::kGltf;
    return MeshFormat::kUnknown;
}

constexpr size_t kBestEarLimit = 256;

bool triangulatePolygon(const uint32_t* poly, size_t n, const double* pos, std::vector<uint32_t>* out) {
    if (n < 3) return true;
    if (n == 3) {
        out->insert(out->end(), poly, poly + 3);
        return true;
    }
    const auto fan = [&]() {
        for (size_t i = 1; i + 1 < n; ++i) {
            out->push_back(poly[0]);
            out->push_back(poly[i]);
            out->push_back(poly[i + 1]);
        }
        return false;
    };
    // A polygon made mostly of repeated corners (box_longline.obj: 936 corners over 8 positions) has
    // no meaningful interior; a few repeats are a slit to a hole (weakly simple), which ear clipping
    // handles because corners at the same position never block an ear.
    {
        std::vector<uint32_t> sorted(poly, poly + n);
        std::sort(sorted.begin(), sorted.end());
        const size_t distinct = static_cast<size_t>(std::unique(sorted.begin(), sorted.end()) - sorted.begin());
        if (distinct < 3 || 4 * (n - distinct) > n) return fan();
    }

    // Newell normal: the best-fit plane's normal, exact for planar polygons, robust for warped ones.
    double nx = 0, ny = 0, nz = 0;
    for (size_t i = 0; i < n; ++i) {
        const double* a = pos + 3ull * poly[i];
        const double* b = pos + 3ull * poly[(i + 1) % n];
        nx += (a[1] - b[1]) * (a[2] + b[2]);
        ny += (a[2] - b[2]) * (a[0] + b[0]);
        nz += (a[0] - b[0]) * (a[1] + b[1]);
    }
    if (!std::isfinite(nx) || !std::isfinite(ny) || !std::isfinite(nz)) return fan();
    // Project by dropping the normal's largest axis, keeping the polygon counter-clockwise.
    const double ax = std::fabs(nx), ay = std::fabs(ny), az = std::fabs(nz);
    int u = 0, v = 1;
    double sign = nz;
    if (ax >= ay && ax >= az) { u = 1; v = 2; sign = nx; }
    else if (ay >= az) { u = 2; v = 0; sign = ny; }
    if (sign == 0) return fan();

    std::vector<double> xy(2 * n);
    for (size_t i = 0; i < n; ++i) {
        const double* p = pos + 3ull * poly[i];
        xy[2 * i] = p[u];
        xy[2 * i + 1] = sign > 0 ? p[v] : -p[v];
    }
    // Doubly linked ring of the remaining vertices.
    std::vector<uint32_t> prev(n), next(n);
    for (size_t i = 0; i < n; ++i) {
        prev[i] = static_cast<uint32_t>((i + n - 1) % n);
        next[i] = static_cast<uint32_t>((i + 1) % n);
    }
    const auto P = [&](uint32_t i) { return &xy[2 * i]; };
    const auto isEar = [&](uint32_t i) {
        const uint32_t a = prev[i], c = next[i];
        if (cross2(P(a), P(i), P(c)) <= 0) return false;  // reflex or flat corner
        for (uint32_t j = next[c]; j != a; j = next[j]) {
            // Only vertices that are not at a corner's position can block the ear.
            const double* q = P(j);
            if ((q[0] == P(a)[0] && q[1] == P(a)[1]) || (q[0] == P(i)[0] && q[1] == P(i)[1]) ||
                (q[0] == P(c)[0] && q[1] == P(c)[1]))
                continue;
            if (inTriangle(P(a), P(i), P(c), q)) return false;
        }
        return true;
    };
    // Shape of the ear at i: area over the sum of squared edges (1/(4 sqrt 3) for an equilateral
    // triangle, 0 for a flat one). Well-shaped triangles are well-conditioned IVMs.
    const auto quality = [&](uint32_t i) {
        const double* a = P(prev[i]);
        const double* b = P(i);
        const double* c = P(next[i]);
        const double l = (b[0] - a[0]) * (b[0] - a[0]) + (b[1] - a[1]) * (b[1] - a[1]) + (c[0] - b[0]) * (c[0] - b[0]) +
                         (c[1] - b[1]) * (c[1] - b[1]) + (a[0] - c[0]) * (a[0] - c[0]) + (a[1] - c[1]) * (a[1] - c[1]);
        return l > 0 ? cross2(a, b, c) / l : 0.0;
    };
    size_t remaining = n;
    uint32_t cur = 0;
    // Emits the ear at i and takes i out of the ring (its own links stay, so prev[i]/next[i] still
    // name its old neighbours).
    const auto clip = [&](uint32_t i) {
        out->push_back(poly[prev[i]]);
        out->push_back(poly[i]);
        out->push_back(poly[next[i]]);
        next[prev[i]] = next[i];
        prev[next[i]] = prev[i];
        --remaining;
    };
    // No ear left: a self-intersecting or numerically flat remainder. Fan what is left from `first`,
    // so the polygon still yields exactly n - 2 triangles.
    const auto fanRemainder = [&](uint32_t first) {
        for (uint32_t j = next[first]; next[j] != first; j = next[j]) {
            out->push_back(poly[first]);
            out->push_back(poly[j]);
            out->push_back(poly[next[j]]);
        }
        return false;
    };
    // Polygons of moderate size clip the best-shaped ear each time (O(n^3) worst, fine up to a few
    // hundred corners); bigger ones take the next ear found (O(n^2) typical).
    if (n <= kBestEarLimit) {
        while (remaining > 3) {
            uint32_t best = UINT32_MAX;
            double best_q = -1;
            uint32_t i = cur;
            for (size_t k = 0; k < remaining; ++k, i = next[i]) {
                if (!isEar(i)) continue;
                const double q = quality(i);
                if (q > best_q) best_q = q, best = i;
            }
            if (best == UINT32_MAX) return fanRemainder(cur);
            clip(best);
            cur = next[best];
        }
    } else {
        size_t misses = 0;
        while (remaining > 3) {
            if (isEar(cur)) {
                clip(cur);
                cur = prev[cur];  // the neighbours' ear status changed; look there first
                misses = 0;
            } else {
                cur = next[cur];
                if (++misses > remaining) return fanRemainder(cur);
            }
        }
    }
    clip(cur);  // the last three corners
    return true;
}

bool importMesh(const std::string& path, SourceMesh* mesh, std::string* error) {
    const auto fail = [&](const std::string& why) {
        if (error) *error = why;
        return false;
    };
    *mesh = SourceMesh{};
    mesh->path = path;

    {
        std::error_code ec;
        const auto status = std::filesystem::status(path, ec);
        if (!ec && std::filesystem::exists(status) && !std::filesystem::is_regular_file(status))
            return fail(std::filesystem::is_directory(status) ? "cannot read: is a directory" : "cannot read: not a regular file");
    }
    std::ifstream file(path, std::ios::binary);
    if (!file) return fail(std::string("cannot open (") + std::strerror(errno) + ")");
    std::string bytes;
    file.seekg(0, std::ios::end);
    const std::streamoff size = file.tellg();
    file.seekg(0, std::ios::beg);
    if (size < 0) return fail("cannot read the file (not a regular file?)");
    try {
        // Advised for huge pages before the zero fill of resize() faults the pages in (large_buffer.h).
        bytes.reserve(static_cast<size_t>(size));
        if (static_cast<size_t>(size) >= kLargeBufferBytes) adviseHugePages(bytes.data(), static_cast<size_t>(size));
        bytes.resize(static_cast<size_t>(size));
    } catch (const std::exception&) {
        return fail("cannot read the file: too large for memory");
    }
    if (size > 0 && !file.read(&bytes[0], size)) return fail("cannot read the file");

    const std::string ext = lowerExtension(path);
    const size_t head = std::min<size_t>(bytes.size(), 64 * 1024);
    const MeshFormat format =
        sniffFormat(reinterpret_cast<const uint8_t*>(bytes.data()), head, bytes.size(), ext);
    switch (format) {
        case MeshFormat::kEmpty: return fail("empty file: no triangles");
        case MeshFormat::kUnknown: return fail("not a mesh file: unrecognised bytes");
        case MeshFormat::kGltf:
        case MeshFormat::kGlb:
        case MeshFormat::kDraco: {
            // glTF and Draco have readers of their own (import/gltf.cpp), which fill the SourceMesh;
            // the pointer form reads the bytes in place.
            std::string why;
            const uint8_t* data = reinterpret_cast<const uint8_t*>(bytes.data());
            const bool ok = format == MeshFormat::kDraco ? importDraco(path, data, bytes.size(), mesh, &why)
                                                         : importGltf(path, data, bytes.size(), mesh, &why);
            mesh->path = path;
            return ok ? true : fail(why);
        }
        default: break;
    }

    if ((format == MeshFormat::kObj || format == MeshFormat::kOff || format == MeshFormat::kStlAscii) &&
        bytes.compare(0, 3, "\xEF\xBB\xBF") == 0)
        bytes.erase(0, 3);  // the sniffer skipped the byte order mark; so must the readers

    CapturedFaces faces;
    if (format != MeshFormat::kOff || !offIsBinary(bytes)) {
        std::string why;
        const bool ok = format == MeshFormat::kObj   ? readObj(bytes, mesh, &faces, &why)
                        : format == MeshFormat::kPly ? readPly(bytes, mesh, &faces, &why)
                        : format == MeshFormat::kOff ? readOff(bytes, mesh, &faces, &why)
                                                     : readStl(bytes, format == MeshFormat::kStlBinary, mesh, &faces, &why);
        if (!ok) return fail(why);
    } else {
        bool ok;
        std::ostringstream messages;
        {
            std::lock_guard<std::mutex> lock(openMeshMutex());
            CaptureImporter importer(mesh, &faces);
            OpenMesh::IO::Options options = OpenMesh::IO::Options::VertexNormal | OpenMesh::IO::Options::VertexTexCoord;
            MemoryBuffer buffer(bytes.data(), bytes.size());
            std::istream in(&buffer);
            // OpenMesh reports problems on omerr (and chatter on omlog); keep them for our message.
            const bool had_cerr = ::omerr().disconnect(std::cerr);
            ::omerr().connect(messages);
            const bool log_enabled = ::omlog().is_enabled();
            ::omlog().disable();
            try {
                ok = OpenMesh::IO::IOManager().read(in, "off", importer, options);
            } catch (const std::exception& e) {
                ok = false;
                messages << e.what();
            }
            ::omerr().flush();
            ::omerr().disconnect(messages);
            if (had_cerr) ::omerr().connect(std::cerr);
            if (log_enabled) ::omlog().enable();
            importer.finishAttributes();
        }
        std::string detail = messages.str();
        while (!detail.empty() && isSpace(static_cast<uint8_t>(detail.back()))) detail.pop_back();
        if (const size_t nl = detail.find_last_of('\n'); nl != std::string::npos) detail = detail.substr(nl + 1);
        if (faces.bad_index)
            return fail(std::string(formatName(format)) + " face " + std::to_string(faces.bad_face) +
                        " uses vertex index " + std::to_string(faces.bad_handle) + ", outside the " +
                        std::to_string(mesh->vertexCount()) + " vertices read");
        if (!ok)
            return fail(std::string("cannot read ") + formatName(format) + " data" +
                        (detail.empty() ? std::string() : " (" + detail + ")"));
    }

    // Faces to triangles, in source order; source_face remembers each triangle's face.
    const size_t face_count = faces.faceCount();
    reserveLarge(&mesh->indices, faces.corners.size());
    reserveLarge(&mesh->source_face, faces.corners.size() / 3 + 1);
    for (size_t f = 0; f < face_count; ++f) {
        const uint32_t* poly = faces.corners.data() + faces.offsets[f];
        const size_t count = faces.offsets[f + 1] - faces.offsets[f];
        if (count == 1) { ++mesh->skipped_points; continue; }
        if (count == 2) { ++mesh->skipped_lines; continue; }
        if (count == 0) continue;
        const size_t before = mesh->indices.size();
        if (!triangulatePolygon(poly, count, mesh->positions.data(), &mesh->indices)) ++mesh->fan_polygons;
        if (count > 3) ++mesh->polygons;
        mesh->source_face.insert(mesh->source_face.end(), (mesh->indices.size() - before) / 3, static_cast<uint32_t>(f));
    }
    if (mesh->indices.empty()) {
        if (mesh->vertexCount() == 0) return fail(std::string(formatName(format)) + " file holds no vertices and no triangles");
        return fail(std::string(formatName(format)) + " file holds no triangles (" + std::to_string(mesh->vertexCount()) +
                    " vertices, " + std::to_string(face_count) + " faces, " + std::to_string(mesh->skipped_lines) +
                    " lines and " + std::to_string(mesh->skipped_points) + " points skipped)");
    }
    if (!mesh->normals.empty() && mesh->normals.size() != 3 * mesh->vertexCount()) mesh->normals.clear();
    if (!mesh->texcoords.empty() && mesh->texcoords.size() != 2 * mesh->vertexCount()) mesh->texcoords.clear();
    return true;
}

}  // namespace ivm
