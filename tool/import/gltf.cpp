// glTF 2.0 and Draco readers (see gltf.h for what is read).
//
// tinygltf parses the JSON and loads the buffers; everything after that is done here, because
// tinygltf 2.7 only parses: it neither applies sparse accessors, nor expands strips and fans, nor
// checks that an accessor fits its buffer view or that an index fits the vertex count. Every
// accessor is therefore bounds-checked before a byte of it is read, and every index is checked
// against its primitive's vertex count; a broken file gives an error that names the mesh and the
// primitive, never a read outside a buffer.
//
// Things about the Debian 12 packages worth knowing (found while writing this):
//   - tinygltf is built without TINYGLTF_ENABLE_DRACO, so KHR_draco_mesh_compression primitives
//     arrive undecoded (their accessors have no bufferView); they are decoded here. And tinygltf
//     2.7 rejects such a primitive outright ("accessor[0] invalid bufferView": it insists that an
//     indices accessor has a bufferView), so that one reference is taken out of the JSON first
//     (removeDracoIndices).
//   - libdraco.so.7 (1.5.5, built with DRACO_TRANSCODER_SUPPORTED) carries and exports its own,
//     older copy of tinygltf's implementation (tinygltf::TinyGLTF::LoadBinaryFromMemory and
//     friends) with a different TinyGLTF layout; linked before libtinygltf.so (as ivm_core links
//     them) it wins, and the 2.7 header's inline destructor then frees a garbage pointer. So
//     tinygltf is compiled into ivm under a namespace of its own (tinygltf_private.h,
//     tinygltf_impl.cpp) and neither shared copy is called.
//   - a Draco primitive whose POSITION accessor already has a bufferView (uncompressed fallback
//     data) is read like any other primitive; only undecoded ones go through Draco here.
//   - tinygltf's default file lookup tries <dir>/<uri> and then ./<uri>, i.e. the current
//     directory. Our own callbacks read files only under the glTF file's directory, with the
//     path as written (2.7 no longer wordexp()-expands paths; older tinygltf did).
//   - tinygltf builds its Value tree recursively: deeply nested JSON (say 20,000 brackets in
//     "extras") overflows the stack. Nesting deeper than 256 levels is refused before parsing.
//   - tinygltf's GLB reader refuses a BIN chunk of length 0 and a second chunk of an unknown type
//     (both allowed by the spec) and can read 8 bytes past a BIN chunk whose length fills the file;
//     the GLB container is checked here first (and rebuilt when needed) before tinygltf sees it.
//
// Choices:
//   - instancing: a mesh referenced by k nodes gives its triangles k times (one copy per node, each
//     with its own world transform), in pre-order traversal of the scene. A node reached twice (not
//     a tree) is an error, which also rules out cycles.
//   - morph targets and skins are not evaluated: positions are the base positions, placed by the
//     node's world transform.
//   - normals/texcoords: kept only when every primitive instance that contributes vertices has a
//     usable one; otherwise the attribute is dropped for the whole mesh (a SourceMesh attribute is
//     all or nothing). An attribute of an unsupported type counts as absent; one that is out of
//     bounds is an error.
//   - a TRIANGLES primitive whose index count is not a multiple of 3 is an error (a trailing partial
//     triangle would otherwise vanish silently).
//   - CESIUM_RTC: the centre is added to every world position after the node transforms (no axis
//     conversion).
//   - quaternions are normalised before use (files store them rounded to float32).
//   - EXT_meshopt_compression / KHR_meshopt_compression / EXT_mesh_gpu_instancing listed in
//     extensionsRequired are refused with a message (their geometry would be wrong or missing).
#include "import/gltf.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <memory>
#include <new>
#include <sys/stat.h>

#include <draco/compression/decode.h>
#include <draco/mesh/mesh.h>
#include <draco/point_cloud/point_cloud.h>
#include <nlohmann/json.hpp>

#include "import/tinygltf_private.h"

namespace ivm {

bool looksLikeGlb(const uint8_t* data, size_t size) { return size >= 4 && std::memcmp(data, "glTF", 4) == 0; }

bool looksLikeDraco(const uint8_t* data, size_t size) { return size >= 5 && std::memcmp(data, "DRACO", 5) == 0; }

bool looksLikeGltf(const uint8_t* data, size_t size) {
    size_t i = 0;
    if (size >= 3 && data[0] == 0xEF && data[1] == 0xBB && data[2] == 0xBF) i = 3;
    while (i < size && (data[i] == ' ' || data[i] == '\t' || data[i] == '\r' || data[i] == '\n')) ++i;
    if (i >= size || data[i] != '{') return false;
    static const char kKey[] = "\"asset\"";
    return std::search(data + i, data + size, kKey, kKey + 7) != data + size;
}

bool looksLikeGlb(const std::vector<uint8_t>& bytes) { return looksLikeGlb(bytes.data(), bytes.size()); }
bool looksLikeDraco(const std::vector<uint8_t>& bytes) { return looksLikeDraco(bytes.data(), bytes.size()); }
bool looksLikeGltf(const std::vector<uint8_t>& bytes) { return looksLikeGltf(bytes.data(), bytes.size()); }

namespace {

// The file's bytes, wherever the caller keeps them.
struct ByteView {
    const uint8_t* ptr;
    size_t len;
    size_t size() const { return len; }
    const uint8_t* data() const { return ptr; }
    const uint8_t& operator[](size_t i) const { return ptr[i]; }
};

constexpr int kByte = TINYGLTF_COMPONENT_TYPE_BYTE;                     // 5120
constexpr int kUByte = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;           // 5121
constexpr int kShort = TINYGLTF_COMPONENT_TYPE_SHORT;                   // 5122
constexpr int kUShort = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;         // 5123
constexpr int kUInt = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;             // 5125
constexpr int kFloat = TINYGLTF_COMPONENT_TYPE_FLOAT;                   // 5126

// ---------------------------------------------------------------------------------------------
// Matrices: column-major 4x4 as glTF stores them, m[column * 4 + row].
using Mat4 = std::array<double, 16>;

Mat4 identity() {
    Mat4 m{};
    m[0] = m[5] = m[10] = m[15] = 1.0;
    return m;
}

Mat4 multiply(const Mat4& a, const Mat4& b) {
    Mat4 r{};
    for (int c = 0; c < 4; ++c)
        for (int row = 0; row < 4; ++row) {
            double s = 0.0;
            for (int k = 0; k < 4; ++k) s += a[k * 4 + row] * b[c * 4 + k];
            r[c * 4 + row] = s;
        }
    return r;
}

std::string nodeName(const tinygltf::Model& model, int node) {
    std::string s = "node " + std::to_string(node);
    const std::string& name = model.nodes[static_cast<size_t>(node)].name;
    if (!name.empty()) s += " (\"" + name + "\")";
    return s;
}

bool localMatrix(const tinygltf::Model& model, int index, Mat4* out, std::string* error) {
    const tinygltf::Node& node = model.nodes[static_cast<size_t>(index)];
    const auto bad = [&](const char* what, size_t got) {
        *error = nodeName(model, index) + ": " + what + " has " + std::to_string(got) + " numbers";
        return false;
    };
    if (!node.matrix.empty()) {
        if (node.matrix.size() != 16) return bad("matrix", node.matrix.size());
        std::copy(node.matrix.begin(), node.matrix.end(), out->begin());
        return true;
    }
    if (!node.translation.empty() && node.translation.size() != 3) return bad("translation", node.translation.size());
    if (!node.rotation.empty() && node.rotation.size() != 4) return bad("rotation", node.rotation.size());
    if (!node.scale.empty() && node.scale.size() != 3) return bad("scale", node.scale.size());
    double t[3] = {0, 0, 0}, s[3] = {1, 1, 1};
    double x = 0, y = 0, z = 0, w = 1;
    if (!node.translation.empty()) std::copy(node.translation.begin(), node.translation.end(), t);
    if (!node.scale.empty()) std::copy(node.scale.begin(), node.scale.end(), s);
    if (!node.rotation.empty()) {
        x = node.rotation[0], y = node.rotation[1], z = node.rotation[2], w = node.rotation[3];
        const double n = std::sqrt(x * x + y * y + z * z + w * w);
        if (n > 0 && std::isfinite(n)) x /= n, y /= n, z /= n, w /= n;
    }
    const double r[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
                            {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
                            {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}};
    Mat4& m = *out;
    m = Mat4{};
    for (int c = 0; c < 3; ++c)
        for (int row = 0; row < 3; ++row) m[c * 4 + row] = r[row][c] * s[c];
    for (int row = 0; row < 3; ++row) m[12 + row] = t[row];
    m[15] = 1.0;
    return true;
}

// ---------------------------------------------------------------------------------------------
// Accessors.

int componentSize(int type) {
    switch (type) {
        case kByte:
        case kUByte: return 1;
        case kShort:
        case kUShort: return 2;
        case kUInt:
        case kFloat: return 4;
        default: return 0;
    }
}

const char* componentName(int type) {
    switch (type) {
        case kByte: return "BYTE";
        case kUByte: return "UNSIGNED_BYTE";
        case kShort: return "SHORT";
        case kUShort: return "UNSIGNED_SHORT";
        case TINYGLTF_COMPONENT_TYPE_INT: return "INT";
        case kUInt: return "UNSIGNED_INT";
        case kFloat: return "FLOAT";
        case TINYGLTF_COMPONENT_TYPE_DOUBLE: return "DOUBLE";
        default: return "unknown";
    }
}

const char* typeName(int type) {
    switch (type) {
        case TINYGLTF_TYPE_SCALAR: return "SCALAR";
        case TINYGLTF_TYPE_VEC2: return "VEC2";
        case TINYGLTF_TYPE_VEC3: return "VEC3";
        case TINYGLTF_TYPE_VEC4: return "VEC4";
        case TINYGLTF_TYPE_MAT2: return "MAT2";
        case TINYGLTF_TYPE_MAT3: return "MAT3";
        case TINYGLTF_TYPE_MAT4: return "MAT4";
        default: return "unknown";
    }
}

int componentCount(int type) {
    switch (type) {
        case TINYGLTF_TYPE_SCALAR: return 1;
        case TINYGLTF_TYPE_VEC2: return 2;
        case TINYGLTF_TYPE_VEC3: return 3;
        case TINYGLTF_TYPE_VEC4: return 4;
        default: return 0;  // matrices are never read here
    }
}

// One component as the glTF spec defines its value (normalised integers mapped to [0,1] / [-1,1]).
double readComponent(const uint8_t* p, int type, bool normalized) {
    switch (type) {
        case kByte: {
            int8_t v;
            std::memcpy(&v, p, 1);
            return normalized ? std::max(v / 127.0, -1.0) : v;
        }
        case kUByte: return normalized ? p[0] / 255.0 : p[0];
        case kShort: {
            int16_t v;
            std::memcpy(&v, p, 2);
            return normalized ? std::max(v / 32767.0, -1.0) : v;
        }
        case kUShort: {
            uint16_t v;
            std::memcpy(&v, p, 2);
            return normalized ? v / 65535.0 : v;
        }
        case kUInt: {
            uint32_t v;
            std::memcpy(&v, p, 4);
            return normalized ? v / 4294967295.0 : v;
        }
        case kFloat: {
            float v;
            std::memcpy(&v, p, 4);
            return v;
        }
        default: return 0.0;
    }
}

class Accessors {
public:
    // `zero_fill_limit`: the most elements an accessor without a bufferView (all zeros, plus its
    // sparse values) may declare; it keeps a tiny hostile file from asking for gigabytes.
    Accessors(const tinygltf::Model& model, uint64_t zero_fill_limit) : model_(model), zero_fill_limit_(zero_fill_limit) {}

    // The bytes of a buffer view, bounds-checked against its buffer.
    bool view(int index, const uint8_t** data, size_t* size, std::string* error) const {
        if (index < 0 || static_cast<size_t>(index) >= model_.bufferViews.size()) {
            *error = "bufferView " + std::to_string(index) + " does not exist (" +
                     std::to_string(model_.bufferViews.size()) + " buffer views)";
            return false;
        }
        const tinygltf::BufferView& bv = model_.bufferViews[static_cast<size_t>(index)];
        if (bv.buffer < 0 || static_cast<size_t>(bv.buffer) >= model_.buffers.size()) {
            *error = "bufferView " + std::to_string(index) + " refers to buffer " + std::to_string(bv.buffer) +
                     ", which does not exist";
            return false;
        }
        const std::vector<unsigned char>& buffer = model_.buffers[static_cast<size_t>(bv.buffer)].data;
        if (bv.byteOffset > buffer.size() || bv.byteLength > buffer.size() - bv.byteOffset) {
            *error = "bufferView " + std::to_string(index) + " (offset " + std::to_string(bv.byteOffset) +
                     ", length " + std::to_string(bv.byteLength) + ") runs past the end of buffer " +
                     std::to_string(bv.buffer) + " (" + std::to_string(buffer.size()) + " bytes)";
            return false;
        }
        *data = buffer.data() + bv.byteOffset;
        *size = bv.byteLength;
        return true;
    }

    // Reads accessor `index` into count * components doubles.
    bool read(int index, std::vector<double>* out, std::string* error) const {
        if (index < 0 || static_cast<size_t>(index) >= model_.accessors.size()) {
            *error = "accessor " + std::to_string(index) + " does not exist (" + std::to_string(model_.accessors.size()) +
                     " accessors)";
            return false;
        }
        const tinygltf::Accessor& a = model_.accessors[static_cast<size_t>(index)];
        const std::string name = "accessor " + std::to_string(index);
        const int csize = componentSize(a.componentType);
        const int ncomp = componentCount(a.type);
        if (csize == 0 || ncomp == 0) {
            *error = name + " has unsupported type " + typeName(a.type) + " of " + componentName(a.componentType);
            return false;
        }
        const size_t elem = static_cast<size_t>(csize) * static_cast<size_t>(ncomp);
        const size_t count = a.count;
        if (a.bufferView >= 0) {
            const uint8_t* data;
            size_t size;
            if (!view(a.bufferView, &data, &size, error)) return prefix(name, error);
            const size_t declared = model_.bufferViews[static_cast<size_t>(a.bufferView)].byteStride;
            const size_t stride = declared ? declared : elem;
            if (stride < elem) {
                *error = name + ": byteStride " + std::to_string(stride) + " is smaller than one element (" +
                         std::to_string(elem) + " bytes)";
                return false;
            }
            if (count > 0) {
                const unsigned __int128 need = static_cast<unsigned __int128>(a.byteOffset) +
                                               static_cast<unsigned __int128>(stride) * (count - 1) + elem;
                if (need > size) {
                    *error = name + " (" + std::to_string(count) + " x " + std::to_string(elem) + " bytes, stride " +
                             std::to_string(stride) + ", offset " + std::to_string(a.byteOffset) +
                             ") runs past the end of bufferView " + std::to_string(a.bufferView) + " (" +
                             std::to_string(size) + " bytes)";
                    return false;
                }
            }
            out->resize(count * static_cast<size_t>(ncomp));
            const uint8_t* p = data + a.byteOffset;
            double* o = out->data();
            for (size_t i = 0; i < count; ++i, p += stride)
                for (int c = 0; c < ncomp; ++c) *o++ = readComponent(p + c * csize, a.componentType, a.normalized);
        } else {
            if (count > zero_fill_limit_) {
                *error = name + " has no bufferView and declares " + std::to_string(count) +
                         " elements, more than this file can plausibly hold";
                return false;
            }
            out->assign(count * static_cast<size_t>(ncomp), 0.0);
        }
        if (a.sparse.isSparse && !applySparse(a, name, elem, ncomp, csize, out, error)) return false;
        return true;
    }

    const tinygltf::Accessor* get(int index) const {
        if (index < 0 || static_cast<size_t>(index) >= model_.accessors.size()) return nullptr;
        return &model_.accessors[static_cast<size_t>(index)];
    }

private:
    static bool prefix(const std::string& name, std::string* error) {
        *error = name + ": " + *error;
        return false;
    }

    bool applySparse(const tinygltf::Accessor& a, const std::string& name, size_t elem, int ncomp, int csize,
                     std::vector<double>* out, std::string* error) const {
        const auto& s = a.sparse;
        if (s.count < 0 || static_cast<size_t>(s.count) > a.count) {
            *error = name + ": sparse count " + std::to_string(s.count) + " is outside 0.." + std::to_string(a.count);
            return false;
        }
        const size_t n = static_cast<size_t>(s.count);
        const int isize = componentSize(s.indices.componentType);
        if (s.indices.componentType != kUByte && s.indices.componentType != kUShort && s.indices.componentType != kUInt) {
            *error = name + ": sparse indices have component type " + componentName(s.indices.componentType) +
                     " (must be an unsigned integer)";
            return false;
        }
        const uint8_t *idata, *vdata;
        size_t isz, vsz;
        if (!view(s.indices.bufferView, &idata, &isz, error)) return prefix(name + " sparse indices", error);
        if (!view(s.values.bufferView, &vdata, &vsz, error)) return prefix(name + " sparse values", error);
        if (s.indices.byteOffset < 0 || s.values.byteOffset < 0 ||
            static_cast<unsigned __int128>(s.indices.byteOffset) + static_cast<unsigned __int128>(n) * isize > isz ||
            static_cast<unsigned __int128>(s.values.byteOffset) + static_cast<unsigned __int128>(n) * elem > vsz) {
            *error = name + ": sparse indices or values run past the end of their bufferView";
            return false;
        }
        idata += s.indices.byteOffset;
        vdata += s.values.byteOffset;
        for (size_t i = 0; i < n; ++i) {
            const double target = readComponent(idata + i * static_cast<size_t>(isize), s.indices.componentType, false);
            if (!(target < static_cast<double>(a.count))) {
                *error = name + ": sparse index " + std::to_string(static_cast<uint64_t>(target)) +
                         " is out of range (" + std::to_string(a.count) + " elements)";
                return false;
            }
            const size_t t = static_cast<size_t>(target);
            for (int c = 0; c < ncomp; ++c)
                (*out)[t * static_cast<size_t>(ncomp) + static_cast<size_t>(c)] =
                    readComponent(vdata + i * elem + static_cast<size_t>(c) * static_cast<size_t>(csize), a.componentType,
                                  a.normalized);
        }
        return true;
    }

    const tinygltf::Model& model_;
    uint64_t zero_fill_limit_;
};

// ---------------------------------------------------------------------------------------------
// Draco (shared by .drc files and KHR_draco_mesh_compression).

// Geometry in one local frame: what a primitive or a Draco mesh decodes to.
struct Geometry {
    std::vector<double> positions;    // 3 per vertex
    std::vector<float> normals;       // empty or 3 per vertex
    std::vector<float> texcoords;     // empty or 2 per vertex
    std::vector<uint32_t> triangles;  // 3 per triangle
    uint64_t lines = 0, points = 0;   // skipped primitives' segment / point counts
};

bool readDracoAttribute(const draco::PointCloud& pc, const draco::PointAttribute* att, int components,
                        std::vector<double>* out, std::string* error) {
    const uint32_t n = pc.num_points();
    out->resize(static_cast<size_t>(n) * static_cast<size_t>(components));
    float v[4];
    for (uint32_t p = 0; p < n; ++p) {
        const draco::AttributeValueIndex avi = att->mapped_index(draco::PointIndex(p));
        if (avi.value() >= att->size() ||
            !att->ConvertValue<float>(avi, static_cast<int8_t>(components), v)) {
            *error = "Draco attribute value of point " + std::to_string(p) + " cannot be read";
            return false;
        }
        for (int c = 0; c < components; ++c) (*out)[static_cast<size_t>(p) * components + c] = v[c];
    }
    return true;
}

// Fills `g` from a decoded Draco mesh. The attributes are found by unique id (glTF extension) or,
// where an id is -1, by their named type (raw .drc files).
bool fromDraco(const draco::Mesh& dm, int position_id, int normal_id, int texcoord_id, Geometry* g,
               std::string* error) {
    const auto find = [&](int id, draco::GeometryAttribute::Type type) -> const draco::PointAttribute* {
        if (id >= 0) return dm.GetAttributeByUniqueId(static_cast<uint32_t>(id));
        return dm.GetNamedAttribute(type);
    };
    const draco::PointAttribute* pos = find(position_id, draco::GeometryAttribute::POSITION);
    if (pos == nullptr) {
        *error = "Draco data has no POSITION attribute";
        return false;
    }
    if (pos->num_components() < 1) {
        *error = "Draco POSITION attribute has no components";
        return false;
    }
    if (!readDracoAttribute(dm, pos, 3, &g->positions, error)) return false;
    std::vector<double> tmp;
    const draco::PointAttribute* nrm =
        normal_id == -2 ? nullptr : find(normal_id, draco::GeometryAttribute::NORMAL);
    if (nrm != nullptr && nrm->num_components() == 3 && readDracoAttribute(dm, nrm, 3, &tmp, error))
        g->normals.assign(tmp.begin(), tmp.end());
    const draco::PointAttribute* uv =
        texcoord_id == -2 ? nullptr : find(texcoord_id, draco::GeometryAttribute::TEX_COORD);
    if (uv != nullptr && uv->num_components() >= 2 && readDracoAttribute(dm, uv, 2, &tmp, error))
        g->texcoords.assign(tmp.begin(), tmp.end());
    const uint32_t points = dm.num_points();
    g->triangles.resize(static_cast<size_t>(dm.num_faces()) * 3);
    for (uint32_t f = 0; f < dm.num_faces(); ++f) {
        const draco::Mesh::Face& face = dm.face(draco::FaceIndex(f));
        for (int k = 0; k < 3; ++k) {
            const uint32_t v = face[k].value();
            if (v >= points) {
                *error = "Draco face " + std::to_string(f) + " uses point " + std::to_string(v) + ", outside the " +
                         std::to_string(points) + " points";
                return false;
            }
            g->triangles[static_cast<size_t>(f) * 3 + k] = v;
        }
    }
    return true;
}

// ---------------------------------------------------------------------------------------------
// glTF primitives.

struct Importer {
    const tinygltf::Model& model;
    Accessors accessors;
    bool quantization = false;  // KHR_mesh_quantization: integer positions/normals/texcoords allowed
    std::map<std::pair<int, int>, Geometry> cache;  // (mesh, primitive) -> decoded local geometry

    Importer(const tinygltf::Model& m, uint64_t zero_fill_limit) : model(m), accessors(m, zero_fill_limit) {
        for (const std::string& e : m.extensionsUsed)
            if (e == "KHR_mesh_quantization") quantization = true;
    }

    std::string primitiveName(int mesh, int prim) const {
        std::string s = "mesh " + std::to_string(mesh);
        const std::string& name = model.meshes[static_cast<size_t>(mesh)].name;
        if (!name.empty()) s += " (\"" + name + "\")";
        return s + " primitive " + std::to_string(prim);
    }

    // Whether an attribute accessor may be read as float data for `components` components.
    bool usable(const tinygltf::Accessor& a, int components, bool texcoord) const {
        if (a.type != (components == 3 ? TINYGLTF_TYPE_VEC3 : TINYGLTF_TYPE_VEC2)) return false;
        if (a.componentType == kFloat) return true;
        if (texcoord && a.normalized && (a.componentType == kUByte || a.componentType == kUShort)) return true;
        return quantization && componentSize(a.componentType) > 0 && a.componentType != kUInt;
    }

    // Reads an optional attribute; false only for an error (absent/unusable leaves `out` empty).
    bool optionalAttribute(const tinygltf::Primitive& p, const char* semantic, int components, size_t vertices,
                           std::vector<double>* out, std::string* error) const {
        out->clear();
        const auto it = p.attributes.find(semantic);
        if (it == p.attributes.end()) return true;
        const tinygltf::Accessor* a = accessors.get(it->second);
        if (a == nullptr) {
            *error = std::string(semantic) + " refers to accessor " + std::to_string(it->second) + ", which does not exist";
            return false;
        }
        if (!usable(*a, components, components == 2)) return true;
        if (a->count != vertices) {
            *error = std::string(semantic) + " has " + std::to_string(a->count) + " elements but POSITION has " +
                     std::to_string(vertices);
            return false;
        }
        return accessors.read(it->second, out, error);
    }

    bool decodeDraco(const tinygltf::Value& ext, Geometry* g, std::string* error) const {
        if (!ext.IsObject() || !ext.Has("bufferView") || !ext.Get("bufferView").IsNumber()) {
            *error = "KHR_draco_mesh_compression has no bufferView";
            return false;
        }
        const uint8_t* data;
        size_t size;
        if (!accessors.view(ext.Get("bufferView").GetNumberAsInt(), &data, &size, error)) {
            *error = "KHR_draco_mesh_compression: " + *error;
            return false;
        }
        int ids[3] = {-2, -2, -2};  // -2: not requested by the primitive
        const char* semantics[3] = {"POSITION", "NORMAL", "TEXCOORD_0"};
        const tinygltf::Value& atts = ext.Get("attributes");
        for (int i = 0; i < 3; ++i)
            if (atts.IsObject() && atts.Has(semantics[i]) && atts.Get(semantics[i]).IsNumber())
                ids[i] = atts.Get(semantics[i]).GetNumberAsInt();
        if (ids[0] < 0) {
            *error = "KHR_draco_mesh_compression has no POSITION attribute id";
            return false;
        }
        draco::DecoderBuffer buffer;
        buffer.Init(reinterpret_cast<const char*>(data), size);
        draco::Decoder decoder;
        auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
        if (!decoded.ok()) {
            *error = "KHR_draco_mesh_compression: cannot decode the Draco data (" + decoded.status().error_msg_string() + ")";
            return false;
        }
        const std::unique_ptr<draco::Mesh> dm = std::move(decoded).value();
        if (ids[1] >= 0 && dm->GetAttributeByUniqueId(static_cast<uint32_t>(ids[1])) == nullptr) ids[1] = -2;
        if (ids[2] >= 0 && dm->GetAttributeByUniqueId(static_cast<uint32_t>(ids[2])) == nullptr) ids[2] = -2;
        if (dm->GetAttributeByUniqueId(static_cast<uint32_t>(ids[0])) == nullptr) {
            *error = "KHR_draco_mesh_compression: the Draco data has no attribute with id " + std::to_string(ids[0]) +
                     " (POSITION)";
            return false;
        }
        if (!fromDraco(*dm, ids[0], ids[1], ids[2], g, error)) {
            *error = "KHR_draco_mesh_compression: " + *error;
            return false;
        }
        return true;
    }

    // Decodes one primitive into local geometry holding only its referenced vertices.
    bool decode(int mesh_index, int prim_index, Geometry* g, std::string* error) const {
        const tinygltf::Primitive& p = model.meshes[static_cast<size_t>(mesh_index)].primitives[static_cast<size_t>(prim_index)];
        const int mode = p.mode < 0 ? TINYGLTF_MODE_TRIANGLES : p.mode;
        const auto pos_it = p.attributes.find("POSITION");

        if (mode == TINYGLTF_MODE_POINTS || mode == TINYGLTF_MODE_LINE || mode == TINYGLTF_MODE_LINE_LOOP ||
            mode == TINYGLTF_MODE_LINE_STRIP) {
            const tinygltf::Accessor* a = p.indices >= 0 ? accessors.get(p.indices)
                                          : pos_it != p.attributes.end() ? accessors.get(pos_it->second)
                                                                         : nullptr;
            const uint64_t n = a ? a->count : 0;
            if (mode == TINYGLTF_MODE_POINTS) g->points = n;
            else if (mode == TINYGLTF_MODE_LINE) g->lines = n / 2;
            else if (mode == TINYGLTF_MODE_LINE_STRIP) g->lines = n >= 2 ? n - 1 : 0;
            else g->lines = n >= 2 ? n : 0;
            return true;
        }
        if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN) {
            *error = "unknown primitive mode " + std::to_string(mode);
            return false;
        }

        // KHR_draco_mesh_compression, unless the accessors already carry (fallback or decoded) data.
        const auto draco_it = p.extensions.find("KHR_draco_mesh_compression");
        const tinygltf::Accessor* pos_acc = pos_it != p.attributes.end() ? accessors.get(pos_it->second) : nullptr;
        if (draco_it != p.extensions.end() && (pos_acc == nullptr || pos_acc->bufferView < 0)) {
            Geometry full;
            if (!decodeDraco(draco_it->second, &full, error)) return false;
            if (mode == TINYGLTF_MODE_TRIANGLE_FAN) {
                *error = "KHR_draco_mesh_compression with mode TRIANGLE_FAN";
                return false;
            }
            compact(full, full.triangles, g);
            return true;
        }

        if (pos_it == p.attributes.end()) {
            *error = "has no POSITION attribute";
            return false;
        }
        if (pos_acc == nullptr) {
            *error = "POSITION refers to accessor " + std::to_string(pos_it->second) + ", which does not exist";
            return false;
        }
        const bool pos_ok = pos_acc->type == TINYGLTF_TYPE_VEC3 &&
                            (pos_acc->componentType == kFloat ||
                             (quantization && componentSize(pos_acc->componentType) > 0 && pos_acc->componentType != kUInt));
        if (!pos_ok) {
            *error = std::string("POSITION accessor ") + std::to_string(pos_it->second) + " is " + typeName(pos_acc->type) +
                     " of " + componentName(pos_acc->componentType) + "; it must be VEC3 of FLOAT";
            return false;
        }
        Geometry full;
        if (!accessors.read(pos_it->second, &full.positions, error)) return false;
        const size_t vertices = pos_acc->count;
        std::vector<double> tmp;
        if (!optionalAttribute(p, "NORMAL", 3, vertices, &tmp, error)) return false;
        full.normals.assign(tmp.begin(), tmp.end());
        if (!optionalAttribute(p, "TEXCOORD_0", 2, vertices, &tmp, error)) return false;
        full.texcoords.assign(tmp.begin(), tmp.end());

        // The index sequence: the indices accessor, or 0..n-1.
        std::vector<uint32_t> sequence;
        if (p.indices >= 0) {
            const tinygltf::Accessor* ia = accessors.get(p.indices);
            if (ia == nullptr) {
                *error = "indices refer to accessor " + std::to_string(p.indices) + ", which does not exist";
                return false;
            }
            if (ia->type != TINYGLTF_TYPE_SCALAR ||
                (ia->componentType != kUByte && ia->componentType != kUShort && ia->componentType != kUInt)) {
                *error = std::string("indices accessor ") + std::to_string(p.indices) + " is " + typeName(ia->type) + " of " +
                         componentName(ia->componentType) + "; it must be SCALAR of an unsigned integer type";
                return false;
            }
            if (!accessors.read(p.indices, &tmp, error)) return false;
            sequence.resize(tmp.size());
            for (size_t i = 0; i < tmp.size(); ++i) {
                if (!(tmp[i] < static_cast<double>(vertices))) {
                    *error = "index " + std::to_string(static_cast<uint64_t>(tmp[i])) + " (at position " + std::to_string(i) +
                             ") is out of range: the primitive has " + std::to_string(vertices) + " vertices";
                    return false;
                }
                sequence[i] = static_cast<uint32_t>(tmp[i]);
            }
        } else {
            if (vertices > UINT32_MAX) {
                *error = "has too many vertices";
                return false;
            }
            sequence.resize(vertices);
            for (size_t i = 0; i < vertices; ++i) sequence[i] = static_cast<uint32_t>(i);
        }

        std::vector<uint32_t> tris;
        const size_t n = sequence.size();
        if (mode == TINYGLTF_MODE_TRIANGLES) {
            if (n % 3 != 0) {
                *error = "TRIANGLES with " + std::to_string(n) + " indices, not a multiple of 3";
                return false;
            }
            tris = std::move(sequence);
        } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
            // glTF: triangle i = (v[i], v[i + 1 + i % 2], v[i + 2 - i % 2]).
            for (size_t i = 0; i + 2 < n; ++i) {
                tris.push_back(sequence[i]);
                tris.push_back(sequence[i + 1 + i % 2]);
                tris.push_back(sequence[i + 2 - i % 2]);
            }
        } else {
            // glTF: triangle i = (v[i + 1], v[i + 2], v[0]).
            for (size_t i = 0; i + 2 < n; ++i) {
                tris.push_back(sequence[i + 1]);
                tris.push_back(sequence[i + 2]);
                tris.push_back(sequence[0]);
            }
        }
        compact(full, tris, g);
        return true;
    }

    // Copies the vertices `tris` references (in their original order) and renumbers the triangles.
    static void compact(const Geometry& full, const std::vector<uint32_t>& tris, Geometry* g) {
        const size_t nv = full.positions.size() / 3;
        std::vector<uint32_t> remap(nv, UINT32_MAX);
        for (uint32_t v : tris) remap[v] = 0;
        uint32_t next = 0;
        for (size_t v = 0; v < nv; ++v)
            if (remap[v] == 0) remap[v] = next++;
        const bool with_n = full.normals.size() == 3 * nv, with_t = full.texcoords.size() == 2 * nv;
        g->positions.reserve(3 * static_cast<size_t>(next));
        for (size_t v = 0; v < nv; ++v) {
            if (remap[v] == UINT32_MAX) continue;
            g->positions.insert(g->positions.end(), &full.positions[3 * v], &full.positions[3 * v] + 3);
            if (with_n) g->normals.insert(g->normals.end(), &full.normals[3 * v], &full.normals[3 * v] + 3);
            if (with_t) g->texcoords.insert(g->texcoords.end(), &full.texcoords[2 * v], &full.texcoords[2 * v] + 2);
        }
        g->triangles.resize(tris.size());
        for (size_t i = 0; i < tris.size(); ++i) g->triangles[i] = remap[tris[i]];
    }
};

// Appends one instance of `g` under world transform `m` (plus `offset`, the CESIUM_RTC centre).
struct Output {
    SourceMesh* mesh;
    bool normals = true, texcoords = true;  // every contributing instance had them so far

    bool append(const Geometry& g, const Mat4& m, const double offset[3], std::string* error) {
        mesh->skipped_lines += g.lines;
        mesh->skipped_points += g.points;
        const size_t nv = g.positions.size() / 3;
        if (nv == 0 && g.triangles.empty()) return true;
        const size_t base = mesh->vertexCount();
        if (nv > UINT32_MAX - base) {
            *error = "the scene has more than 2^32 - 1 vertices";
            return false;
        }
        for (size_t v = 0; v < nv; ++v) {
            const double x = g.positions[3 * v], y = g.positions[3 * v + 1], z = g.positions[3 * v + 2];
            for (int r = 0; r < 3; ++r)
                mesh->positions.push_back(m[r] * x + m[4 + r] * y + m[8 + r] * z + m[12 + r] + offset[r]);
        }
        // Normals go through the cofactor matrix of the upper 3x3, i.e. det * inverse transpose, with
        // the sign of det taken out; it exists even for a singular transform.
        const double a = m[0], b = m[4], c = m[8], d = m[1], e = m[5], f = m[9], gg = m[2], h = m[6], i = m[10];
        const double cof[9] = {e * i - f * h, -(d * i - f * gg), d * h - e * gg,
                               -(b * i - c * h), a * i - c * gg, -(a * h - b * gg),
                               b * f - c * e, -(a * f - c * d), a * e - b * d};  // row-major C[r][c]
        const double det = a * cof[0] + b * cof[1] + c * cof[2];
        const bool mirrored = det < 0;
        if (normals && g.normals.size() == 3 * nv) {
            const double sgn = mirrored ? -1.0 : 1.0;
            for (size_t v = 0; v < nv; ++v) {
                const double nx = g.normals[3 * v], ny = g.normals[3 * v + 1], nz = g.normals[3 * v + 2];
                double o[3];
                // M^-T = C / det, with C[r][c] the cofactor of element (r, c).
                for (int r = 0; r < 3; ++r) o[r] = sgn * (cof[3 * r] * nx + cof[3 * r + 1] * ny + cof[3 * r + 2] * nz);
                const double len = std::sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
                for (int r = 0; r < 3; ++r) mesh->normals.push_back(len > 0 ? static_cast<float>(o[r] / len) : 0.0f);
            }
        } else if (normals) {
            normals = false;
            mesh->normals.clear();
            mesh->normals.shrink_to_fit();
        }
        if (texcoords && g.texcoords.size() == 2 * nv) {
            mesh->texcoords.insert(mesh->texcoords.end(), g.texcoords.begin(), g.texcoords.end());
        } else if (texcoords) {
            texcoords = false;
            mesh->texcoords.clear();
            mesh->texcoords.shrink_to_fit();
        }
        for (size_t t = 0; t + 2 < g.triangles.size(); t += 3) {
            const uint32_t v0 = static_cast<uint32_t>(base + g.triangles[t]);
            const uint32_t v1 = static_cast<uint32_t>(base + g.triangles[t + 1]);
            const uint32_t v2 = static_cast<uint32_t>(base + g.triangles[t + 2]);
            mesh->indices.push_back(v0);
            mesh->indices.push_back(mirrored ? v2 : v1);
            mesh->indices.push_back(mirrored ? v1 : v2);
        }
        return true;
    }
};

// ---------------------------------------------------------------------------------------------
// File access for tinygltf: only under the glTF file's directory, paths taken literally.

struct FsContext {
    std::string base;  // directory of the glTF file, as passed to tinygltf
};

bool fsFileExists(const std::string& path, void* user) {
    const FsContext* ctx = static_cast<const FsContext*>(user);
    // tinygltf tries base/uri, then ./uri; the second would read from the current directory.
    if (ctx->base.empty() || path.compare(0, ctx->base.size(), ctx->base) != 0) return false;
    struct stat st;
    return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

std::string fsExpand(const std::string& path, void*) { return path; }

bool fsRead(std::vector<unsigned char>* out, std::string* err, const std::string& path, void*) {
    std::ifstream f(path, std::ios::binary);
    if (!f) {
        if (err) *err = "cannot open " + path;
        return false;
    }
    out->assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
    if (f.bad()) {
        if (err) *err = "cannot read " + path;
        return false;
    }
    return true;
}

bool fsWrite(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
    if (err) *err = "writing is not supported";
    return false;
}

// Images are never needed: accept each one without decoding it.
bool ignoreImage(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
    return true;
}

uint32_t le32(const uint8_t* p) { return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24; }

void put32(std::vector<uint8_t>* out, uint32_t v) {
    for (int k = 0; k < 4; ++k) out->push_back(static_cast<uint8_t>(v >> (8 * k)));
}

// The chunks of a GLB, checked. `canonical`: tinygltf reads the bytes as they are; otherwise (an
// empty or unknown second chunk, unpadded chunks, stray bytes) a normalised copy must be built.
struct GlbParts {
    const uint8_t* json = nullptr;
    size_t json_len = 0;
    const uint8_t* bin = nullptr;
    size_t bin_len = 0;
    size_t length = 0;
    bool canonical = true;
};

bool splitGlb(ByteView bytes, GlbParts* parts, std::string* error) {
    const size_t n = bytes.size();
    if (n < 20) {
        *error = "truncated GLB: " + std::to_string(n) + " bytes, less than the 20-byte header";
        return false;
    }
    const uint32_t version = le32(&bytes[4]), length = le32(&bytes[8]);
    if (version != 2) {
        *error = "GLB version " + std::to_string(version) + " is not supported (only glTF 2.0)";
        return false;
    }
    if (length > n) {
        *error = "truncated GLB: the header says " + std::to_string(length) + " bytes, the file has " + std::to_string(n);
        return false;
    }
    if (length < 20) {
        *error = "broken GLB: length field " + std::to_string(length) + " is smaller than the header";
        return false;
    }
    const uint32_t json_len = le32(&bytes[12]), json_type = le32(&bytes[16]);
    if (json_type != 0x4E4F534Au) {
        *error = "broken GLB: the first chunk is not JSON";
        return false;
    }
    if (json_len == 0 || json_len > length - 20) {
        *error = "truncated GLB: the JSON chunk (" + std::to_string(json_len) + " bytes) runs past the end of the file";
        return false;
    }
    parts->json = &bytes[20];
    parts->json_len = json_len;
    parts->length = length;
    parts->canonical = json_len % 4 == 0;
    const size_t bin_at = 20 + static_cast<size_t>(json_len);
    if (length - bin_at >= 8) {
        const uint32_t len = le32(&bytes[bin_at]), type = le32(&bytes[bin_at + 4]);
        if (len > length - bin_at - 8) {
            *error = "truncated GLB: chunk 1 (" + std::to_string(len) + " bytes) runs past the end of the file";
            return false;
        }
        if (type == 0x004E4942u && len > 0) {
            parts->bin = &bytes[bin_at + 8];
            parts->bin_len = len;
            if (len % 4 != 0) parts->canonical = false;
        } else {
            parts->canonical = false;  // empty BIN chunk or an unknown chunk: left out
        }
    } else if (length != bin_at) {
        parts->canonical = false;  // 1..7 stray bytes after the JSON chunk
    }
    return true;
}

// A GLB of exactly a JSON chunk and (when `bin` is not null) a BIN chunk, both padded.
std::vector<uint8_t> assembleGlb(const uint8_t* json, size_t json_len, const uint8_t* bin, size_t bin_len) {
    const size_t jpad = (4 - json_len % 4) % 4, bpad = (4 - bin_len % 4) % 4;
    std::vector<uint8_t> out = {'g', 'l', 'T', 'F'};
    put32(&out, 2);
    put32(&out, 0);  // total length, below
    put32(&out, static_cast<uint32_t>(json_len + jpad));
    put32(&out, 0x4E4F534Au);
    out.insert(out.end(), json, json + json_len);
    out.insert(out.end(), jpad, ' ');
    if (bin != nullptr) {
        put32(&out, static_cast<uint32_t>(bin_len + bpad));
        put32(&out, 0x004E4942u);
        out.insert(out.end(), bin, bin + bin_len);
        out.insert(out.end(), bpad, 0);
    }
    const uint32_t total = static_cast<uint32_t>(out.size());
    for (int k = 0; k < 4; ++k) out[8 + k] = static_cast<uint8_t>(total >> (8 * k));
    return out;
}

// tinygltf turns JSON into its Value tree recursively (ParseJsonAsValue), so a few thousand nested
// brackets (e.g. in "extras") overflow the stack. Real glTF nests a handful of levels deep; the
// text is checked before tinygltf sees it.
constexpr size_t kMaxJsonDepth = 256;

bool jsonTooDeep(const uint8_t* text, size_t size) {
    size_t depth = 0;
    bool in_string = false;
    for (size_t i = 0; i < size; ++i) {
        const uint8_t c = text[i];
        if (in_string) {
            if (c == '\\') ++i;
            else if (c == '"') in_string = false;
        } else if (c == '"') {
            in_string = true;
        } else if (c == '[' || c == '{') {
            if (++depth > kMaxJsonDepth) return true;
        } else if ((c == ']' || c == '}') && depth > 0) {
            --depth;
        }
    }
    return false;
}

// tinygltf 2.7 refuses a primitive whose indices accessor has no bufferView ("accessor[i] invalid
// bufferView"), which is exactly how KHR_draco_mesh_compression primitives are written. Their
// indices come from the Draco data, so the reference is removed from the JSON before tinygltf
// parses it. Returns false (and leaves `out` alone) when nothing needs changing or the text is not
// JSON (tinygltf then reports that).
bool removeDracoIndices(const uint8_t* text, size_t size, std::string* out) {
    static const char kExt[] = "KHR_draco_mesh_compression";
    if (std::search(text, text + size, kExt, kExt + sizeof(kExt) - 1) == text + size) return false;
    nlohmann::json doc = nlohmann::json::parse(text, text + size, nullptr, false);
    if (doc.is_discarded() || !doc.is_object()) return false;
    const auto meshes = doc.find("meshes");
    const auto accessors = doc.find("accessors");
    if (meshes == doc.end() || !meshes->is_array()) return false;
    bool changed = false;
    for (auto& m : *meshes) {
        if (!m.is_object() || !m.contains("primitives") || !m["primitives"].is_array()) continue;
        for (auto& p : m["primitives"]) {
            if (!p.is_object() || !p.contains("extensions") || !p["extensions"].is_object() ||
                !p["extensions"].contains(kExt) || !p.contains("indices") || !p["indices"].is_number_unsigned())
                continue;
            const size_t i = p["indices"].get<size_t>();
            const bool has_view = accessors != doc.end() && accessors->is_array() && i < accessors->size() &&
                                  (*accessors)[i].is_object() && (*accessors)[i].contains("bufferView");
            if (has_view) continue;
            p.erase("indices");
            changed = true;
        }
    }
    if (!changed) return false;
    *out = doc.dump();
    return true;
}

std::string trimmed(std::string s) {
    while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
    for (char& c : s)
        if (c == '\n') c = ';';
    return s;
}

std::string directoryOf(const std::string& path) {
    const size_t slash = path.find_last_of('/');
    if (slash == std::string::npos) return ".";
    if (slash == 0) return "/";
    return path.substr(0, slash);
}

bool importGltfImpl(const std::string& path, ByteView bytes, SourceMesh* mesh, std::string* error) {
    const bool binary = looksLikeGlb(bytes.data(), bytes.size());
    std::vector<uint8_t> rebuilt;
    const uint8_t* data = bytes.data();
    size_t size = bytes.size();
    std::string patched;
    if (binary) {
        GlbParts parts;
        if (!splitGlb(bytes, &parts, error)) return false;
        if (jsonTooDeep(parts.json, parts.json_len)) {
            *error = "glTF JSON is nested more than " + std::to_string(kMaxJsonDepth) + " levels deep";
            return false;
        }
        size = parts.length;
        const bool changed = removeDracoIndices(parts.json, parts.json_len, &patched);
        if (changed || !parts.canonical) {
            rebuilt = changed ? assembleGlb(reinterpret_cast<const uint8_t*>(patched.data()), patched.size(), parts.bin,
                                            parts.bin_len)
                              : assembleGlb(parts.json, parts.json_len, parts.bin, parts.bin_len);
            data = rebuilt.data();
            size = rebuilt.size();
        }
    } else {
        if (bytes.size() >= 3 && bytes[0] == 0xEF && bytes[1] == 0xBB && bytes[2] == 0xBF) data += 3, size -= 3;
        if (jsonTooDeep(data, size)) {
            *error = "glTF JSON is nested more than " + std::to_string(kMaxJsonDepth) + " levels deep";
            return false;
        }
        if (removeDracoIndices(data, size, &patched)) {
            data = reinterpret_cast<const uint8_t*>(patched.data());
            size = patched.size();
        }
    }
    if (size > std::numeric_limits<unsigned int>::max()) {
        *error = "glTF file larger than 4 GiB";
        return false;
    }

    FsContext ctx{directoryOf(path)};
    tinygltf::TinyGLTF loader;
    tinygltf::FsCallbacks fs{&fsFileExists, &fsExpand, &fsRead, &fsWrite, &ctx};
    loader.SetFsCallbacks(fs);
    loader.SetImageLoader(&ignoreImage, nullptr);
    tinygltf::Model model;
    std::string err, warn;
    const bool ok = binary ? loader.LoadBinaryFromMemory(&model, &err, &warn, data, static_cast<unsigned int>(size), ctx.base)
                           : loader.LoadASCIIFromString(&model, &err, &warn, reinterpret_cast<const char*>(data),
                                                        static_cast<unsigned int>(size), ctx.base);
    if (!ok) {
        err = trimmed(err);
        *error = "cannot read glTF" + (err.empty() ? std::string() : ": " + err);
        return false;
    }

    // tinygltf reads a glTF 1.0 file (objects keyed by name) as a 2.0 file with nothing in it.
    if (model.asset.version.compare(0, 2, "2.") != 0 && model.asset.version != "2") {
        *error = "glTF version \"" + model.asset.version + "\" is not supported (only glTF 2.0)";
        return false;
    }
    for (const std::string& e : model.extensionsRequired)
        if (e == "EXT_meshopt_compression" || e == "KHR_meshopt_compression" || e == "EXT_mesh_gpu_instancing") {
            *error = "glTF extension " + e + " is required by the file but not supported";
            return false;
        }

    // CESIUM_RTC centre.
    double offset[3] = {0, 0, 0};
    const auto rtc = model.extensions.find("CESIUM_RTC");
    if (rtc != model.extensions.end() && rtc->second.IsObject() && rtc->second.Has("center")) {
        const tinygltf::Value& c = rtc->second.Get("center");
        if (!c.IsArray() || c.ArrayLen() != 3 || !c.Get(0).IsNumber() || !c.Get(1).IsNumber() || !c.Get(2).IsNumber()) {
            *error = "CESIUM_RTC centre is not 3 numbers";
            return false;
        }
        for (int k = 0; k < 3; ++k) offset[k] = c.Get(k).GetNumberAsDouble();
    }

    // Roots: the default scene, else scene 0, else every node nobody lists as a child.
    const size_t node_count = model.nodes.size();
    std::vector<int> roots;
    if (!model.scenes.empty()) {
        const int s = model.defaultScene >= 0 ? model.defaultScene : 0;
        if (static_cast<size_t>(s) >= model.scenes.size()) {
            *error = "default scene " + std::to_string(s) + " does not exist (" + std::to_string(model.scenes.size()) +
                     " scenes)";
            return false;
        }
        roots = model.scenes[static_cast<size_t>(s)].nodes;
    } else {
        std::vector<char> child(node_count, 0);
        for (const tinygltf::Node& nd : model.nodes)
            for (int c : nd.children)
                if (c >= 0 && static_cast<size_t>(c) < node_count) child[static_cast<size_t>(c)] = 1;
        for (size_t i = 0; i < node_count; ++i)
            if (!child[i]) roots.push_back(static_cast<int>(i));
    }

    // Buffers are what accessors without a bufferView are measured against.
    uint64_t buffer_bytes = bytes.size();
    for (const tinygltf::Buffer& b : model.buffers) buffer_bytes += b.data.size();
    Importer importer(model, (uint64_t(1) << 20) + 16 * buffer_bytes);
    Output output{mesh};
    std::vector<char> visited(node_count, 0);
    struct Item {
        int node;
        Mat4 parent;
    };
    std::vector<Item> stack;
    for (auto r = roots.rbegin(); r != roots.rend(); ++r) stack.push_back({*r, identity()});
    uint64_t primitives = 0;
    while (!stack.empty()) {
        const Item item = stack.back();
        stack.pop_back();
        if (item.node < 0 || static_cast<size_t>(item.node) >= node_count) {
            *error = "node " + std::to_string(item.node) + " does not exist (" + std::to_string(node_count) + " nodes)";
            return false;
        }
        if (visited[static_cast<size_t>(item.node)]) {
            *error = nodeName(model, item.node) + " is reached twice: glTF nodes must form trees";
            return false;
        }
        visited[static_cast<size_t>(item.node)] = 1;
        const tinygltf::Node& node = model.nodes[static_cast<size_t>(item.node)];
        Mat4 local = identity();
        if (!localMatrix(model, item.node, &local, error)) return false;
        const Mat4 world = multiply(item.parent, local);
        if (node.mesh >= 0) {
            if (static_cast<size_t>(node.mesh) >= model.meshes.size()) {
                *error = nodeName(model, item.node) + " refers to mesh " + std::to_string(node.mesh) + ", which does not exist";
                return false;
            }
            const tinygltf::Mesh& m = model.meshes[static_cast<size_t>(node.mesh)];
            for (size_t p = 0; p < m.primitives.size(); ++p) {
                const auto key = std::make_pair(node.mesh, static_cast<int>(p));
                auto it = importer.cache.find(key);
                if (it == importer.cache.end()) {
                    Geometry g;
                    if (!importer.decode(node.mesh, static_cast<int>(p), &g, error)) {
                        *error = "glTF " + importer.primitiveName(node.mesh, static_cast<int>(p)) + ": " + *error;
                        return false;
                    }
                    it = importer.cache.emplace(key, std::move(g)).first;
                }
                if (!output.append(it->second, world, offset, error)) return false;
                ++primitives;
            }
        }
        for (auto c = node.children.rbegin(); c != node.children.rend(); ++c) stack.push_back({*c, world});
    }
    if (!output.normals) mesh->normals.clear();
    if (!output.texcoords) mesh->texcoords.clear();
    if (mesh->indices.empty()) {
        *error = "glTF scene has no triangles (" + std::to_string(primitives) + " primitive instances, " +
                 std::to_string(mesh->skipped_lines) + " line segments and " + std::to_string(mesh->skipped_points) +
                 " points skipped)";
        return false;
    }
    return true;
}

bool importDracoImpl(ByteView bytes, SourceMesh* mesh, std::string* error) {
    draco::DecoderBuffer probe;
    probe.Init(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    auto type = draco::Decoder::GetEncodedGeometryType(&probe);
    if (!type.ok()) {
        *error = "cannot read Draco data (" + type.status().error_msg_string() + ")";
        return false;
    }
    draco::DecoderBuffer buffer;
    buffer.Init(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    draco::Decoder decoder;
    if (type.value() == draco::POINT_CLOUD) {
        auto pc = decoder.DecodePointCloudFromBuffer(&buffer);
        if (!pc.ok()) {
            *error = "cannot decode Draco point cloud (" + pc.status().error_msg_string() + ")";
            return false;
        }
        mesh->skipped_points = std::move(pc).value()->num_points();
        *error = "Draco point cloud has no triangles (" + std::to_string(mesh->skipped_points) + " points)";
        return false;
    }
    if (type.value() != draco::TRIANGULAR_MESH) {
        *error = "unknown Draco geometry type " + std::to_string(static_cast<int>(type.value()));
        return false;
    }
    auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
    if (!decoded.ok()) {
        *error = "cannot decode Draco mesh (" + decoded.status().error_msg_string() + ")";
        return false;
    }
    const std::unique_ptr<draco::Mesh> dm = std::move(decoded).value();
    Geometry g;
    if (!fromDraco(*dm, -1, -1, -1, &g, error)) return false;
    if (g.triangles.empty()) {
        mesh->skipped_points = dm->num_points();
        *error = "Draco mesh has no triangles (" + std::to_string(dm->num_points()) + " points)";
        return false;
    }
    mesh->positions = std::move(g.positions);
    mesh->normals = std::move(g.normals);
    mesh->texcoords = std::move(g.texcoords);
    mesh->indices = std::move(g.triangles);
    return true;
}

template <typename F>
bool guarded(const char* what, SourceMesh* mesh, std::string* error, F&& body) {
    std::string why;
    bool ok = false;
    try {
        ok = body(&why);
    } catch (const std::bad_alloc&) {
        why = std::string("out of memory while reading ") + what;
    } catch (const std::exception& e) {
        why = std::string("cannot read ") + what + " (" + e.what() + ")";
    } catch (...) {
        why = std::string("cannot read ") + what;
    }
    if (!ok) {
        mesh->positions.clear();
        mesh->indices.clear();
        mesh->normals.clear();
        mesh->texcoords.clear();
        if (error) *error = why.empty() ? std::string("cannot read ") + what : why;
    }
    return ok;
}

void reset(const std::string& path, SourceMesh* mesh) {
    *mesh = SourceMesh{};
    mesh->path = path;
}

}  // namespace

bool importGltf(const std::string& path, const uint8_t* data, size_t size, SourceMesh* mesh, std::string* error) {
    reset(path, mesh);
    return guarded("glTF", mesh, error, [&](std::string* why) { return importGltfImpl(path, ByteView{data, size}, mesh, why); });
}

bool importDraco(const std::string& path, const uint8_t* data, size_t size, SourceMesh* mesh, std::string* error) {
    reset(path, mesh);
    return guarded("Draco", mesh, error, [&](std::string* why) { return importDracoImpl(ByteView{data, size}, mesh, why); });
}

bool importGltf(const std::string& path, const std::vector<uint8_t>& bytes, SourceMesh* mesh, std::string* error) {
    return importGltf(path, bytes.data(), bytes.size(), mesh, error);
}

bool importDraco(const std::string& path, const std::vector<uint8_t>& bytes, SourceMesh* mesh, std::string* error) {
    return importDraco(path, bytes.data(), bytes.size(), mesh, error);
}

}  // namespace ivm
