// import/gltf.cpp: glTF (JSON and GLB) and Draco readers, on the shared real files and on synthetic
// files built here whose expected triangles and world positions are worked out by hand.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

#include <nlohmann/json.hpp>

#include "import/gltf.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const fs::path kShared = IVM_SHARED_MESHES_DIR;

std::vector<uint8_t> readBytes(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

std::vector<uint8_t> bytesOf(const std::string& s) { return std::vector<uint8_t>(s.begin(), s.end()); }

struct Result {
    bool ok = false;
    std::string error;
    ivm::SourceMesh mesh;
};

// Imports a file by its content (GLB, glTF JSON or Draco), as the sniffer will.
Result importFile(const fs::path& p) {
    Result r;
    const std::vector<uint8_t> bytes = readBytes(p);
    if (ivm::looksLikeDraco(bytes))
        r.ok = ivm::importDraco(p.string(), bytes, &r.mesh, &r.error);
    else
        r.ok = ivm::importGltf(p.string(), bytes, &r.mesh, &r.error);
    return r;
}

Result importJson(const json& j, const std::string& path = "/nonexistent/synthetic.gltf") {
    Result r;
    r.ok = ivm::importGltf(path, bytesOf(j.dump()), &r.mesh, &r.error);
    return r;
}

#define REQUIRE_SHARED()                                                              \
    do {                                                                              \
        if (!fs::is_directory(kShared)) GTEST_SKIP() << "no shared meshes at " << kShared; \
    } while (0)

struct Bounds {
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
};

Bounds boundsOf(const ivm::SourceMesh& m) {
    Bounds b;
    for (size_t v = 0; v < m.vertexCount(); ++v)
        for (int k = 0; k < 3; ++k) {
            b.lo[k] = std::min(b.lo[k], m.positions[3 * v + k]);
            b.hi[k] = std::max(b.hi[k], m.positions[3 * v + k]);
        }
    return b;
}

void expectValid(const ivm::SourceMesh& m) {
    for (uint32_t i : m.indices) ASSERT_LT(i, m.vertexCount());
    if (!m.normals.empty()) {
        EXPECT_EQ(m.normals.size(), 3 * m.vertexCount());
    }
    if (!m.texcoords.empty()) {
        EXPECT_EQ(m.texcoords.size(), 2 * m.vertexCount());
    }
}

// The world position of corner k of triangle t.
std::array<double, 3> corner(const ivm::SourceMesh& m, size_t t, int k) {
    const uint32_t v = m.indices[3 * t + k];
    return {m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2]};
}

// ---------------------------------------------------------------------------------------------
// Synthetic files.

std::string base64(const std::vector<uint8_t>& in) {
    static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    size_t i = 0;
    for (; i + 2 < in.size(); i += 3) {
        const uint32_t v = uint32_t(in[i]) << 16 | uint32_t(in[i + 1]) << 8 | in[i + 2];
        for (int k = 3; k >= 0; --k) out += t[(v >> (6 * k)) & 63];
    }
    if (i + 1 == in.size()) {
        const uint32_t v = uint32_t(in[i]) << 16;
        out += t[(v >> 18) & 63], out += t[(v >> 12) & 63], out += "==";
    } else if (i + 2 == in.size()) {
        const uint32_t v = uint32_t(in[i]) << 16 | uint32_t(in[i + 1]) << 8;
        out += t[(v >> 18) & 63], out += t[(v >> 12) & 63], out += t[(v >> 6) & 63], out += '=';
    }
    return out;
}

// A glTF document with one buffer; add() appends data (4-byte aligned) and a bufferView for it.
struct Doc {
    json j;
    std::vector<uint8_t> bin;

    Doc() {
        j["asset"] = {{"version", "2.0"}};
        j["bufferViews"] = json::array();
        j["accessors"] = json::array();
        j["meshes"] = json::array();
        j["nodes"] = json::array();
    }

    template <typename T>
    int view(const std::vector<T>& values, int stride = 0) {
        while (bin.size() % 4) bin.push_back(0);
        const size_t offset = bin.size();
        const size_t n = values.size() * sizeof(T);
        bin.resize(offset + n);
        std::memcpy(bin.data() + offset, values.data(), n);
        json v = {{"buffer", 0}, {"byteOffset", offset}, {"byteLength", n}};
        if (stride) v["byteStride"] = stride;
        j["bufferViews"].push_back(v);
        return static_cast<int>(j["bufferViews"].size()) - 1;
    }

    int accessor(json a) {
        j["accessors"].push_back(std::move(a));
        return static_cast<int>(j["accessors"].size()) - 1;
    }

    int positions(const std::vector<float>& xyz) {
        return accessor({{"bufferView", view(xyz)}, {"componentType", 5126}, {"count", xyz.size() / 3}, {"type", "VEC3"}});
    }

    template <typename T>
    int indices(const std::vector<T>& idx) {
        const int ct = sizeof(T) == 1 ? 5121 : sizeof(T) == 2 ? 5123 : 5125;
        return accessor({{"bufferView", view(idx)}, {"componentType", ct}, {"count", idx.size()}, {"type", "SCALAR"}});
    }

    int mesh(json primitives) {
        j["meshes"].push_back({{"primitives", std::move(primitives)}});
        return static_cast<int>(j["meshes"].size()) - 1;
    }

    int node(json n) {
        j["nodes"].push_back(std::move(n));
        return static_cast<int>(j["nodes"].size()) - 1;
    }

    // Embedded base64 buffer.
    json finish() {
        json out = j;
        if (bin.empty()) return out;  // tinygltf refuses an empty data: URI
        out["buffers"] = json::array({{{"byteLength", bin.size()},
                                       {"uri", "data:application/octet-stream;base64," + base64(bin)}}});
        return out;
    }

    // GLB with the buffer in the BIN chunk.
    std::vector<uint8_t> glb() {
        json out = j;
        while (bin.size() % 4) bin.push_back(0);
        out["buffers"] = json::array({{{"byteLength", bin.size()}}});
        std::string text = out.dump();
        while (text.size() % 4) text += ' ';
        std::vector<uint8_t> g = {'g', 'l', 'T', 'F'};
        const auto put = [&](uint32_t v) {
            for (int k = 0; k < 4; ++k) g.push_back(static_cast<uint8_t>(v >> (8 * k)));
        };
        put(2);
        put(static_cast<uint32_t>(12 + 8 + text.size() + 8 + bin.size()));
        put(static_cast<uint32_t>(text.size()));
        put(0x4E4F534Au);
        g.insert(g.end(), text.begin(), text.end());
        put(static_cast<uint32_t>(bin.size()));
        put(0x004E4942u);
        g.insert(g.end(), bin.begin(), bin.end());
        return g;
    }
};

// A single-node document around one mesh.
json singleMesh(Doc& d, json primitives) {
    const int m = d.mesh(std::move(primitives));
    d.node({{"mesh", m}});
    d.j["scenes"] = json::array({{{"nodes", {0}}}});
    d.j["scene"] = 0;
    return d.finish();
}

fs::path scratchDir(const std::string& name) {
    fs::path p = fs::temp_directory_path() / ("ivm_gltf_test_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Sniffing helpers.

TEST(GltfSniff, ByContent) {
    EXPECT_TRUE(ivm::looksLikeGltf(bytesOf("\xEF\xBB\xBF \n\t{\"asset\":{\"version\":\"2.0\"}}")));
    EXPECT_TRUE(ivm::looksLikeGltf(bytesOf("{\"buffers\":[], \"asset\": {}}")));
    EXPECT_FALSE(ivm::looksLikeGltf(bytesOf("{\"no\": 1}")));
    EXPECT_FALSE(ivm::looksLikeGltf(bytesOf("ply\n{\"asset\"")));
    EXPECT_FALSE(ivm::looksLikeGltf({}));
    EXPECT_TRUE(ivm::looksLikeGlb(bytesOf("glTF\x02")));
    EXPECT_FALSE(ivm::looksLikeGlb(bytesOf("glT")));
    EXPECT_TRUE(ivm::looksLikeDraco(bytesOf("DRACO\x02\x02")));
    EXPECT_FALSE(ivm::looksLikeDraco(bytesOf("DRAC")));
}

TEST(GltfSniff, GlbNamedDrcIsFoundByItsBytes) {
    REQUIRE_SHARED();
    const fs::path dir = scratchDir("renamed");
    fs::copy_file(kShared / "gltf/Box.glb", dir / "Box.drc");
    const std::vector<uint8_t> bytes = readBytes(dir / "Box.drc");
    EXPECT_TRUE(ivm::looksLikeGlb(bytes));
    EXPECT_FALSE(ivm::looksLikeDraco(bytes));
    EXPECT_FALSE(ivm::looksLikeGltf(bytes));
    const Result r = importFile(dir / "Box.drc");
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 12u);
    // And the other way round: a Draco file is not glTF.
    const std::vector<uint8_t> drc = readBytes(kShared / "draco/cube_att.drc");
    EXPECT_TRUE(ivm::looksLikeDraco(drc));
    EXPECT_FALSE(ivm::looksLikeGlb(drc));
    EXPECT_FALSE(ivm::looksLikeGltf(drc));
    fs::remove_all(dir);
}

// ---------------------------------------------------------------------------------------------
// Real files (counts per ../shared/meshes/MANIFEST.md).

struct Expected {
    const char* path;
    size_t triangles;
};

TEST(GltfShared, TriangleCounts) {
    REQUIRE_SHARED();
    const Expected cases[] = {
        {"planar/TriangleWithoutIndices.gltf", 1},
        {"planar/Triangle/Triangle.gltf", 1},
        {"tiny_scale/AnimatedMorphCube/AnimatedMorphCube.gltf", 12},
        {"tiny_scale/content_5__23_23_23.glb", 12},
        {"scan/Duck.glb", 4212},
        {"far_origin/one_face_123_cesium_rtc/one_face_123_cesium_rtc.gltf", 1},
        {"draco/Box_Draco.glb", 12},
        {"gltf/Box.glb", 12},
        {"gltf/box01.glb", 12},
        {"gltf/zero-sized-bin-chunk-issue-440.glb", 1},
        {"gltf/SimpleMeshes.gltf", 2},  // one triangle, instanced by two nodes
        {"gltf/SimpleSparseAccessor/SimpleSparseAccessor.gltf", 12},
        {"gltf/Mesh_PrimitiveMode_04/Mesh_PrimitiveMode_04.gltf", 2},  // strip
        {"gltf/Mesh_PrimitiveMode_05/Mesh_PrimitiveMode_05.gltf", 2},  // fan
        {"gltf/2CylinderEngine.glb", 121496},                          // 75,730 unique, instanced
        {"draco/cube_att.drc", 12},
        {"draco/test_nm.obj.edgebreaker.cl4.2.2.drc", 170},
        {"draco/test_nm.obj.sequential.cl3.2.2.drc", 170},
        {"draco/octagon_preserved.drc", 6},
        {"draco/car.drc", 1744},
    };
    for (const Expected& e : cases) {
        SCOPED_TRACE(e.path);
        const Result r = importFile(kShared / e.path);
        ASSERT_TRUE(r.ok) << r.error;
        EXPECT_EQ(r.mesh.triangleCount(), e.triangles);
        EXPECT_EQ(r.mesh.skipped_lines, 0u);
        EXPECT_EQ(r.mesh.skipped_points, 0u);
        expectValid(r.mesh);
    }
}

TEST(GltfShared, TriangleWithoutIndices) {
    REQUIRE_SHARED();
    const Result r = importFile(kShared / "planar/TriangleWithoutIndices.gltf");
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.vertexCount(), 3u);
    EXPECT_EQ(r.mesh.positions, (std::vector<double>{0, 0, 0, 1, 0, 0, 0, 1, 0}));
    EXPECT_EQ(r.mesh.indices, (std::vector<uint32_t>{0, 1, 2}));
    EXPECT_TRUE(r.mesh.normals.empty());
    EXPECT_EQ(r.mesh.path, (kShared / "planar/TriangleWithoutIndices.gltf").string());
}

TEST(GltfShared, DuckNodeScaleApplied) {
    REQUIRE_SHARED();
    const Result r = importFile(kShared / "scan/Duck.glb");
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.vertexCount(), 2399u);
    // Accessor bounds [-69.2985, 9.92937, -61.3282]..[96.1799, 163.97, 53.9252] under the root
    // node's uniform scale 0.01 (stored as float32 0.00999999977648).
    const double s = 0.009999999776482582;
    const double lo[3] = {-69.29850006103516, 9.929369926452637, -61.32819747924805};
    const double hi[3] = {96.17990112304688, 163.97000122070312, 53.92519760131836};
    const Bounds b = boundsOf(r.mesh);
    for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(b.lo[k], lo[k] * s, 1e-12);
        EXPECT_NEAR(b.hi[k], hi[k] * s, 1e-12);
    }
    // Normals and texcoords are present, normalised.
    ASSERT_EQ(r.mesh.normals.size(), 3 * r.mesh.vertexCount());
    EXPECT_EQ(r.mesh.texcoords.size(), 2 * r.mesh.vertexCount());
    for (size_t v = 0; v < r.mesh.vertexCount(); ++v) {
        const float* n = &r.mesh.normals[3 * v];
        EXPECT_NEAR(std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]), 1.0, 1e-5);
    }
}

TEST(GltfShared, CesiumRtcCentreAdded) {
    REQUIRE_SHARED();
    const Result r = importFile(kShared / "far_origin/one_face_123_cesium_rtc/one_face_123_cesium_rtc.gltf");
    ASSERT_TRUE(r.ok) << r.error;
    const Bounds b = boundsOf(r.mesh);
    // Local bounds [1, 0.01, 0]..[3, 0.109982, 0] plus the centre (-123.4, 234.5, 345678.9).
    EXPECT_NEAR(b.lo[0], 1 - 123.4, 1e-9);
    EXPECT_NEAR(b.hi[0], 3 - 123.4, 1e-9);
    EXPECT_NEAR(b.lo[1], 0.01 + 234.5, 1e-6);
    EXPECT_NEAR(b.hi[1], 0.109982 + 234.5, 1e-6);
    EXPECT_EQ(b.lo[2], 345678.9);
    EXPECT_EQ(b.hi[2], 345678.9);
}

TEST(GltfShared, DracoInGlbMatchesPlainBox) {
    REQUIRE_SHARED();
    const Result d = importFile(kShared / "draco/Box_Draco.glb");
    const Result p = importFile(kShared / "gltf/Box.glb");
    ASSERT_TRUE(d.ok) << d.error;
    ASSERT_TRUE(p.ok) << p.error;
    EXPECT_EQ(d.mesh.triangleCount(), 12u);
    EXPECT_EQ(d.mesh.vertexCount(), 24u);
    EXPECT_EQ(d.mesh.normals.size(), 72u);  // NORMAL mapped through the extension's attribute id
    const Bounds bd = boundsOf(d.mesh), bp = boundsOf(p.mesh);
    for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(bd.lo[k], bp.lo[k], 1e-3);  // Draco quantisation
        EXPECT_NEAR(bd.hi[k], bp.hi[k], 1e-3);
        EXPECT_NEAR(bd.lo[k], -0.5, 1e-3);
        EXPECT_NEAR(bd.hi[k], 0.5, 1e-3);
    }
}

TEST(GltfShared, DracoFiles) {
    REQUIRE_SHARED();
    const Result cube = importFile(kShared / "draco/cube_att.drc");
    ASSERT_TRUE(cube.ok) << cube.error;
    EXPECT_EQ(cube.mesh.vertexCount(), 24u);
    EXPECT_EQ(cube.mesh.normals.size(), 72u);
    EXPECT_EQ(cube.mesh.texcoords.size(), 48u);
    const Bounds b = boundsOf(cube.mesh);
    for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(b.lo[k], 0.0, 1e-3);
        EXPECT_NEAR(b.hi[k], 1.0, 1e-3);
    }
    const Result car = importFile(kShared / "draco/car.drc");
    ASSERT_TRUE(car.ok) << car.error;
    EXPECT_EQ(car.mesh.vertexCount(), 1856u);
    const Bounds c = boundsOf(car.mesh);
    EXPECT_NEAR(c.lo[0], -2.43091, 1e-3);
    EXPECT_NEAR(c.hi[1], 2.58437, 1e-3);
}

TEST(GltfShared, DracoPointCloudIsAnError) {
    REQUIRE_SHARED();
    for (auto [file, points] : {std::pair<const char*, uint64_t>{"draco/pc_color.drc", 7733}, {"draco/cube_pc.drc", 24}}) {
        SCOPED_TRACE(file);
        const Result r = importFile(kShared / file);
        EXPECT_FALSE(r.ok);
        EXPECT_NE(r.error.find("Draco point cloud has no triangles"), std::string::npos) << r.error;
        EXPECT_EQ(r.mesh.skipped_points, points);
        EXPECT_EQ(r.mesh.triangleCount(), 0u);
    }
}

TEST(GltfShared, LinesAndPointsAreCountedAndSkipped) {
    REQUIRE_SHARED();
    const Result lines = importFile(kShared / "gltf/Mesh_PrimitiveMode_01/Mesh_PrimitiveMode_01.gltf");
    EXPECT_FALSE(lines.ok);
    EXPECT_NE(lines.error.find("no triangles"), std::string::npos) << lines.error;
    EXPECT_EQ(lines.mesh.skipped_lines, 4u);  // LINES over 8 vertices
    const Result points = importFile(kShared / "gltf/Mesh_PrimitiveMode_00/Mesh_PrimitiveMode_00.gltf");
    EXPECT_FALSE(points.ok);
    EXPECT_EQ(points.mesh.skipped_points, 1024u);
}

TEST(GltfShared, BrokenFilesGiveErrors) {
    REQUIRE_SHARED();
    const char* files[] = {"robustness/IndexOutOfRange/IndexOutOfRange.gltf",
                           "robustness/BoundsChecking_invalid-buffer-index/invalid-buffer-index.gltf",
                           "robustness/BoundsChecking_integer-out-of-bounds/integer-out-of-bounds.gltf",
                           "robustness/invalid-primitive-indices.gltf"};
    for (const char* f : files) {
        SCOPED_TRACE(f);
        if (!fs::exists(kShared / f)) continue;
        const Result r = importFile(kShared / f);
        EXPECT_FALSE(r.ok);
        EXPECT_FALSE(r.error.empty());
    }
    const Result r = importFile(kShared / "robustness/IndexOutOfRange/IndexOutOfRange.gltf");
    EXPECT_NE(r.error.find("primitive 0"), std::string::npos) << r.error;
    EXPECT_NE(r.error.find("out of range"), std::string::npos) << r.error;
}

TEST(GltfShared, SimpleMeshesInstancedTwice) {
    REQUIRE_SHARED();
    const Result r = importFile(kShared / "gltf/SimpleMeshes.gltf");
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.triangleCount(), 2u);
    ASSERT_EQ(r.mesh.vertexCount(), 6u);
    // The second node translates the same triangle by (1, 0, 0).
    for (int k = 0; k < 3; ++k) {
        const auto a = corner(r.mesh, 0, k), b = corner(r.mesh, 1, k);
        EXPECT_EQ(b[0], a[0] + 1.0);
        EXPECT_EQ(b[1], a[1]);
        EXPECT_EQ(b[2], a[2]);
    }
}

// ---------------------------------------------------------------------------------------------
// Synthetic files.

TEST(GltfSynthetic, TriangleStripWinding) {
    Doc d;
    const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0, 0, 2, 0});
    const Result r = importJson(singleMesh(d, {{{"attributes", {{"POSITION", pos}}}, {"mode", 5}}}));
    ASSERT_TRUE(r.ok) << r.error;
    // glTF: (v0 v1 v2), (v1 v3 v2), (v2 v3 v4).
    EXPECT_EQ(r.mesh.indices, (std::vector<uint32_t>{0, 1, 2, 1, 3, 2, 2, 3, 4}));
    // All three keep the same orientation (+z) in the z=0 plane.
    for (size_t t = 0; t < 3; ++t) {
        const auto a = corner(r.mesh, t, 0), b = corner(r.mesh, t, 1), c = corner(r.mesh, t, 2);
        const double z = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        EXPECT_GT(z, 0) << "triangle " << t;
    }
}

TEST(GltfSynthetic, IndexedTriangleFan) {
    Doc d;
    const int pos = d.positions({0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, -1, 1, 0});
    const int idx = d.indices(std::vector<uint16_t>{0, 1, 2, 3, 4});
    const Result r = importJson(singleMesh(d, {{{"attributes", {{"POSITION", pos}}}, {"indices", idx}, {"mode", 6}}}));
    ASSERT_TRUE(r.ok) << r.error;
    // glTF: (v1 v2 v0), (v2 v3 v0), (v3 v4 v0).
    EXPECT_EQ(r.mesh.indices, (std::vector<uint32_t>{1, 2, 0, 2, 3, 0, 3, 4, 0}));
}

TEST(GltfSynthetic, ShortStripAndFanGiveNoTriangles) {
    Doc d;
    const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
    const int two = d.indices(std::vector<uint8_t>{0, 1});
    const Result r = importJson(singleMesh(d, {{{"attributes", {{"POSITION", pos}}}, {"indices", two}, {"mode", 5}},
                                               {{"attributes", {{"POSITION", pos}}}, {"indices", two}, {"mode", 6}},
                                               {{"attributes", {{"POSITION", pos}}}, {"mode", 4}}}));
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 1u);
    EXPECT_EQ(r.mesh.vertexCount(), 3u);  // the two empty primitives contribute no vertices
}

TEST(GltfSynthetic, SparseAccessors) {
    Doc d;
    // Dense positions with vertex 2 replaced by the sparse values.
    const int view = d.view(std::vector<float>{0, 0, 0, 1, 0, 0, 5, 5, 5, 0, 1, 0});
    const int sidx = d.view(std::vector<uint16_t>{2, 0});  // one index (padded)
    const int sval = d.view(std::vector<float>{1, 1, 0});
    const int pos = d.accessor({{"bufferView", view},
                                {"componentType", 5126},
                                {"count", 4},
                                {"type", "VEC3"},
                                {"sparse",
                                 {{"count", 1},
                                  {"indices", {{"bufferView", sidx}, {"componentType", 5123}}},
                                  {"values", {{"bufferView", sval}}}}}});
    // An accessor without a bufferView: zeros, with vertex 1 and 2 set by sparse values.
    const int sidx2 = d.view(std::vector<uint8_t>{1, 2, 0, 0});
    const int sval2 = d.view(std::vector<float>{1, 0, 0, 0, 1, 0});
    const int pos2 = d.accessor({{"componentType", 5126},
                                 {"count", 3},
                                 {"type", "VEC3"},
                                 {"sparse",
                                  {{"count", 2},
                                   {"indices", {{"bufferView", sidx2}, {"componentType", 5121}}},
                                   {"values", {{"bufferView", sval2}}}}}});
    const int idx = d.indices(std::vector<uint32_t>{0, 1, 2, 0, 2, 3});
    const Result r = importJson(singleMesh(d, {{{"attributes", {{"POSITION", pos}}}, {"indices", idx}},
                                               {{"attributes", {{"POSITION", pos2}}}}}));
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.vertexCount(), 7u);
    EXPECT_EQ(std::vector<double>(r.mesh.positions.begin(), r.mesh.positions.begin() + 12),
              (std::vector<double>{0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0}));
    EXPECT_EQ(std::vector<double>(r.mesh.positions.begin() + 12, r.mesh.positions.end()),
              (std::vector<double>{0, 0, 0, 1, 0, 0, 0, 1, 0}));
    EXPECT_EQ(r.mesh.indices, (std::vector<uint32_t>{0, 1, 2, 0, 2, 3, 4, 5, 6}));
}

TEST(GltfSynthetic, SparseIndexOutOfRangeIsAnError) {
    Doc d;
    const int view = d.view(std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0});
    const int sidx = d.view(std::vector<uint16_t>{7, 0});
    const int sval = d.view(std::vector<float>{1, 1, 0});
    const int pos = d.accessor({{"bufferView", view},
                                {"componentType", 5126},
                                {"count", 3},
                                {"type", "VEC3"},
                                {"sparse",
                                 {{"count", 1},
                                  {"indices", {{"bufferView", sidx}, {"componentType", 5123}}},
                                  {"values", {{"bufferView", sval}}}}}});
    const Result r = importJson(singleMesh(d, {{{"attributes", {{"POSITION", pos}}}}}));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("sparse index 7"), std::string::npos) << r.error;
}

TEST(GltfSynthetic, EightBitIndicesStridedAndNormalizedAttributes) {
    Doc d;
    // Interleaved position + normal, 24-byte stride; four vertices, one unreferenced (vertex 3).
    const std::vector<float> inter = {0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 0, 1, 9, 9, 9, 0, 0, 1};
    const int v = d.view(inter, 24);
    d.j["bufferViews"][v]["byteStride"] = 24;
    const int pos = d.accessor({{"bufferView", v}, {"componentType", 5126}, {"count", 4}, {"type", "VEC3"}});
    const int nrm = d.accessor({{"bufferView", v}, {"byteOffset", 12}, {"componentType", 5126}, {"count", 4}, {"type", "VEC3"}});
    const int uv = d.accessor({{"bufferView", d.view(std::vector<uint8_t>{0, 0, 255, 0, 0, 255, 51, 51})},
                               {"componentType", 5121},
                               {"normalized", true},
                               {"count", 4},
                               {"type", "VEC2"}});
    const int idx = d.indices(std::vector<uint8_t>{2, 0, 1});
    const Result r = importJson(
        singleMesh(d, {{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}, {"TEXCOORD_0", uv}}}, {"indices", idx}}}));
    ASSERT_TRUE(r.ok) << r.error;
    // Only referenced vertices are kept, in accessor order: 0, 1, 2; triangle (2, 0, 1).
    EXPECT_EQ(r.mesh.positions, (std::vector<double>{0, 0, 0, 1, 0, 0, 0, 1, 0}));
    EXPECT_EQ(r.mesh.indices, (std::vector<uint32_t>{2, 0, 1}));
    EXPECT_EQ(r.mesh.normals, (std::vector<float>{0, 0, 1, 0, 0, 1, 0, 0, 1}));
    EXPECT_EQ(r.mesh.texcoords, (std::vector<float>{0, 0, 1, 0, 0, 1}));
}

TEST(GltfSynthetic, MeshQuantizationIntegerPositions) {
    Doc d;
    // u16 positions, 8-byte stride (6 bytes + padding), scaled by the node; only allowed with
    // KHR_mesh_quantization.
    const int v = d.view(std::vector<uint16_t>{0, 0, 0, 0, 100, 0, 0, 0, 0, 100, 0, 0}, 8);
    const int pos = d.accessor({{"bufferView", v}, {"componentType", 5123}, {"count", 3}, {"type", "VEC3"}});
    const int m = d.mesh({{{"attributes", {{"POSITION", pos}}}}});
    d.node({{"mesh", m}, {"scale", {0.5, 0.5, 0.5}}});
    Result r = importJson(d.finish());
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("must be VEC3 of FLOAT"), std::string::npos) << r.error;
    d.j["extensionsUsed"] = {"KHR_mesh_quantization"};
    r = importJson(d.finish());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.positions, (std::vector<double>{0, 0, 0, 50, 0, 0, 0, 50, 0}));
}

TEST(GltfSynthetic, HugeAccessorWithoutDataIsRefused) {
    Doc d;
    const int pos = d.accessor({{"componentType", 5126}, {"count", 1000000000000ull}, {"type", "VEC3"}});
    const Result r = importJson(singleMesh(d, {{{"attributes", {{"POSITION", pos}}}}}));
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("no bufferView"), std::string::npos) << r.error;
}

TEST(GltfSynthetic, NodeHierarchyWithTrs) {
    Doc d;
    const int pos = d.positions({1, 0, 0, 0, 1, 0, 0, 0, 1});
    const float s = std::sqrt(0.5f);
    const int nrm = d.accessor({{"bufferView", d.view(std::vector<float>{s, s, 0, s, s, 0, s, s, 0})},
                                {"componentType", 5126},
                                {"count", 3},
                                {"type", "VEC3"}});
    const int m = d.mesh({{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}}}}});
    // root: translate (10, 0, 0), rotate 90 degrees about z, scale 2; child: translate (0, 1, 0),
    // scale (2, 1, 1), holding the mesh.
    const double h = std::sqrt(0.5);
    d.node({{"translation", {10, 0, 0}}, {"rotation", {0, 0, h, h}}, {"scale", {2, 2, 2}}, {"children", {1}}});
    d.node({{"translation", {0, 1, 0}}, {"scale", {2, 1, 1}}, {"mesh", m}});
    d.j["scenes"] = json::array({{{"nodes", {0}}}});
    const Result r = importJson(d.finish());
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.vertexCount(), 3u);
    // By hand: child(p) = (2x, y + 1, z); root(q) = (10 - 2 q.y, 2 q.x, 2 q.z).
    //   (1,0,0) -> (2,1,0) -> (8, 4, 0);  (0,1,0) -> (0,2,0) -> (6, 0, 0);  (0,0,1) -> (0,1,1) -> (8, 0, 2).
    const std::vector<double> expected = {8, 4, 0, 6, 0, 0, 8, 0, 2};
    for (size_t i = 0; i < 9; ++i) EXPECT_NEAR(r.mesh.positions[i], expected[i], 1e-12) << i;
    // Normal (1,1,0)/sqrt2: inverse transpose of the child scale gives (0.5, 1, 0); the rotation
    // turns it into (-1, 0.5, 0); normalised (-2, 1, 0)/sqrt5.
    ASSERT_EQ(r.mesh.normals.size(), 9u);
    for (int v = 0; v < 3; ++v) {
        EXPECT_NEAR(r.mesh.normals[3 * v], -2 / std::sqrt(5.0), 1e-6);
        EXPECT_NEAR(r.mesh.normals[3 * v + 1], 1 / std::sqrt(5.0), 1e-6);
        EXPECT_NEAR(r.mesh.normals[3 * v + 2], 0.0, 1e-6);
    }
}

TEST(GltfSynthetic, MatrixNodeInstancingAndMirror) {
    Doc d;
    const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
    const int m = d.mesh({{{"attributes", {{"POSITION", pos}}}}});
    d.node({{"mesh", m}});
    d.node({{"mesh", m}, {"matrix", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 5, 6, 7, 1}}});  // translate (5, 6, 7)
    d.node({{"mesh", m}, {"scale", {-1, 1, 1}}});                                          // mirror
    d.j["scenes"] = json::array({{{"nodes", {0, 1, 2}}}});
    const Result r = importJson(d.finish());
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.triangleCount(), 3u);  // the mesh once per node
    EXPECT_EQ(corner(r.mesh, 1, 1), (std::array<double, 3>{6, 6, 7}));
    // The mirrored instance has corners 1 and 2 swapped, so it still faces +z.
    EXPECT_EQ(std::vector<uint32_t>(r.mesh.indices.begin() + 6, r.mesh.indices.end()), (std::vector<uint32_t>{6, 8, 7}));
    const auto a = corner(r.mesh, 2, 0), b = corner(r.mesh, 2, 1), c = corner(r.mesh, 2, 2);
    EXPECT_GT((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]), 0);
}

TEST(GltfSynthetic, DefaultSceneAndNoScenes) {
    Doc d;
    const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
    const int m = d.mesh({{{"attributes", {{"POSITION", pos}}}}});
    d.node({{"mesh", m}});
    d.node({{"mesh", m}, {"children", {2}}});
    d.node({{"mesh", m}});
    // No scenes: every root node (0 and 1, with 1's child 2).
    Result r = importJson(d.finish());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 3u);
    // With scenes, `scene` picks scene 1.
    d.j["scenes"] = json::array({{{"nodes", {0}}}, {{"nodes", {1}}}});
    d.j["scene"] = 1;
    r = importJson(d.finish());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 2u);
    d.j.erase("scene");  // scene 0
    r = importJson(d.finish());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 1u);
}

TEST(GltfSynthetic, NormalsDroppedWhenSomePrimitiveLacksThem) {
    Doc d;
    const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
    const int nrm = d.positions({0, 0, 1, 0, 0, 1, 0, 0, 1});
    const int uv = d.accessor({{"bufferView", d.view(std::vector<float>{0, 0, 1, 0, 0, 1})},
                               {"componentType", 5126},
                               {"count", 3},
                               {"type", "VEC2"}});
    const Result r = importJson(singleMesh(d, {{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}, {"TEXCOORD_0", uv}}}},
                                               {{"attributes", {{"POSITION", pos}, {"TEXCOORD_0", uv}}}}}));
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 2u);
    EXPECT_TRUE(r.mesh.normals.empty());
    EXPECT_EQ(r.mesh.texcoords.size(), 12u);
}

TEST(GltfSynthetic, MixedModesCountSkipped) {
    Doc d;
    const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0});
    const Result r = importJson(singleMesh(d, {{{"attributes", {{"POSITION", pos}}}, {"mode", 1}},  // 2 segments
                                               {{"attributes", {{"POSITION", pos}}}, {"mode", 3}},  // strip: 3
                                               {{"attributes", {{"POSITION", pos}}}, {"mode", 2}},  // loop: 4
                                               {{"attributes", {{"POSITION", pos}}}, {"mode", 0}},  // 4 points
                                               {{"attributes", {{"POSITION", pos}}}, {"mode", 5}}}));
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 2u);
    EXPECT_EQ(r.mesh.skipped_lines, 9u);
    EXPECT_EQ(r.mesh.skipped_points, 4u);
}

TEST(GltfSynthetic, IndexOutOfRangeNamesThePrimitive) {
    Doc d;
    const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
    const int good = d.indices(std::vector<uint16_t>{0, 1, 2});
    const int bad = d.indices(std::vector<uint16_t>{0, 1, 3});
    d.j["meshes"].push_back({{"name", "fine"}, {"primitives", {{{"attributes", {{"POSITION", pos}}}, {"indices", good}}}}});
    d.j["meshes"].push_back({{"name", "broken"},
                             {"primitives",
                              {{{"attributes", {{"POSITION", pos}}}, {"indices", good}},
                               {{"attributes", {{"POSITION", pos}}}, {"indices", bad}}}}});
    d.node({{"mesh", 0}});
    d.node({{"mesh", 1}});
    const Result r = importJson(d.finish());
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("mesh 1 (\"broken\") primitive 1"), std::string::npos) << r.error;
    EXPECT_NE(r.error.find("index 3"), std::string::npos) << r.error;
    EXPECT_TRUE(r.mesh.indices.empty());
}

TEST(GltfSynthetic, MalformedStructureGivesErrors) {
    const auto expectError = [](const json& j, const char* needle) {
        const Result r = importJson(j);
        EXPECT_FALSE(r.ok) << needle;
        EXPECT_NE(r.error.find(needle), std::string::npos) << r.error;
    };
    {  // accessor larger than its view
        Doc d;
        const int v = d.view(std::vector<float>{0, 0, 0, 1, 0, 0});
        const int pos = d.accessor({{"bufferView", v}, {"componentType", 5126}, {"count", 3}, {"type", "VEC3"}});
        expectError(singleMesh(d, {{{"attributes", {{"POSITION", pos}}}}}), "runs past the end");
    }
    {  // TRIANGLES with 4 indices
        Doc d;
        const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
        const int idx = d.indices(std::vector<uint16_t>{0, 1, 2, 0});
        expectError(singleMesh(d, {{{"attributes", {{"POSITION", pos}}}, {"indices", idx}}}), "not a multiple of 3");
    }
    {  // POSITION of the wrong type
        Doc d;
        const int pos = d.accessor({{"bufferView", d.view(std::vector<uint16_t>{0, 0, 0, 1, 0, 0, 0, 1, 0, 0})},
                                    {"componentType", 5123},
                                    {"count", 3},
                                    {"type", "VEC3"}});
        expectError(singleMesh(d, {{{"attributes", {{"POSITION", pos}}}}}), "must be VEC3 of FLOAT");
    }
    {  // a node cycle
        Doc d;
        const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
        const int m = d.mesh({{{"attributes", {{"POSITION", pos}}}}});
        d.node({{"mesh", m}, {"children", {1}}});
        d.node({{"children", {0}}});
        d.j["scenes"] = json::array({{{"nodes", {0}}}});
        expectError(d.finish(), "reached twice");
    }
    {  // missing mesh, missing scene
        Doc d;
        d.node({{"mesh", 4}});
        d.j["scenes"] = json::array({{{"nodes", {0}}}});
        expectError(d.finish(), "mesh 4");
        d.j["scene"] = 3;
        expectError(d.finish(), "scene 3");
    }
    {  // glTF 1.0 (tinygltf would read it as an empty 2.0 file)
        Doc d;
        const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
        json j = singleMesh(d, {{{"attributes", {{"POSITION", pos}}}}});
        j["asset"]["version"] = "1.0";
        expectError(j, "glTF version \"1.0\" is not supported");
    }
    {  // brackets nested deep enough to overflow tinygltf's recursive parser
        const std::string deep = "{\"asset\":{\"version\":\"2.0\",\"extras\":" + std::string(100000, '[') +
                                 std::string(100000, ']') + "}}";
        Result r;
        EXPECT_FALSE(ivm::importGltf("deep.gltf", bytesOf(deep), &r.mesh, &r.error));
        EXPECT_NE(r.error.find("nested"), std::string::npos) << r.error;
        // Brackets inside strings do not count.
        Doc d;
        const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
        json j = singleMesh(d, {{{"attributes", {{"POSITION", pos}}}}});
        j["asset"]["generator"] = std::string(1000, '[') + "\\\"" + std::string(1000, '{');
        EXPECT_TRUE(importJson(j).ok);
    }
    {  // not JSON at all / JSON without a mesh
        Result r;
        EXPECT_FALSE(ivm::importGltf("x.gltf", bytesOf("{\"asset\": [1, 2"), &r.mesh, &r.error));
        EXPECT_FALSE(r.error.empty());
        Doc d;
        expectError(d.finish(), "no triangles");
    }
}

TEST(GltfSynthetic, ExternalBufferAndMissingBuffer) {
    const fs::path dir = scratchDir("external");
    Doc d;
    const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
    json j = singleMesh(d, {{{"attributes", {{"POSITION", pos}}}}});
    j["buffers"][0]["uri"] = "tri.bin";
    j["images"] = json::array({{{"uri", "missing_texture.png"}}});  // an absent image is no error
    {
        std::ofstream(dir / "tri.bin", std::ios::binary).write(reinterpret_cast<const char*>(d.bin.data()), d.bin.size());
        std::ofstream(dir / "a.gltf") << j.dump();
    }
    Result r = importFile(dir / "a.gltf");
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 1u);

    j["buffers"][0]["uri"] = "gone.bin";
    std::ofstream(dir / "b.gltf") << j.dump();
    r = importFile(dir / "b.gltf");
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("gone.bin"), std::string::npos) << r.error;

    // A buffer is looked for next to the glTF file only, never in the current directory (which
    // tinygltf's own file lookup would try).
    fs::create_directories(dir / "sub");
    j["buffers"][0]["uri"] = "tri.bin";
    std::ofstream(dir / "sub" / "c.gltf") << j.dump();
    const fs::path cwd = fs::current_path();
    fs::current_path(dir);
    r = importFile(dir / "sub" / "c.gltf");
    fs::current_path(cwd);
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("tri.bin"), std::string::npos) << r.error;
    fs::remove_all(dir);
}

TEST(GltfSynthetic, GlbRoundTripAndTruncation) {
    Doc d;
    const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0});
    const int idx = d.indices(std::vector<uint16_t>{0, 1, 2, 2, 1, 3});
    singleMesh(d, {{{"attributes", {{"POSITION", pos}}}, {"indices", idx}}});
    const std::vector<uint8_t> glb = d.glb();
    Result r;
    ASSERT_TRUE(ivm::importGltf("t.glb", glb, &r.mesh, &r.error)) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 2u);
    // Every truncation fails cleanly: once as cut, once with the length field patched to match (so
    // the chunk walk and tinygltf see the damage).
    for (size_t n = 0; n < glb.size(); ++n) {
        std::vector<uint8_t> cut(glb.begin(), glb.begin() + static_cast<std::ptrdiff_t>(n));
        Result t;
        EXPECT_FALSE(ivm::importGltf("t.glb", cut, &t.mesh, &t.error)) << n;
        EXPECT_FALSE(t.error.empty()) << n;
        if (n >= 12) {
            for (int k = 0; k < 4; ++k) cut[8 + k] = static_cast<uint8_t>(n >> (8 * k));
            Result u;
            const bool ok = ivm::importGltf("t.glb", cut, &u.mesh, &u.error);
            EXPECT_TRUE(!ok && !u.error.empty()) << n;
        }
    }
    // The pointer + size entry point reads the same bytes held in a std::string.
    const std::string held(glb.begin(), glb.end());
    const auto* p = reinterpret_cast<const uint8_t*>(held.data());
    EXPECT_TRUE(ivm::looksLikeGlb(p, held.size()));
    Result s;
    ASSERT_TRUE(ivm::importGltf("t.glb", p, held.size(), &s.mesh, &s.error)) << s.error;
    EXPECT_EQ(s.mesh.indices, r.mesh.indices);
    // Version 1 GLB is refused with a reason.
    std::vector<uint8_t> v1 = glb;
    v1[4] = 1;
    EXPECT_FALSE(ivm::importGltf("t.glb", v1, &r.mesh, &r.error));
    EXPECT_NE(r.error.find("version 1"), std::string::npos) << r.error;
}

TEST(GltfSynthetic, GlbWithEmptyOrUnknownSecondChunk) {
    // glTF allows an empty BIN chunk to be omitted; also tolerate one that is present but empty,
    // and an unknown chunk type, which tinygltf 2.7 refuses on its own.
    Doc d;
    const int pos = d.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
    json j = singleMesh(d, {{{"attributes", {{"POSITION", pos}}}}});  // embedded base64 buffer
    std::string text = j.dump();
    while (text.size() % 4) text += ' ';
    for (uint32_t type : {0x004E4942u, 0x12345678u}) {
        std::vector<uint8_t> g = {'g', 'l', 'T', 'F'};
        const auto put = [&](uint32_t v) {
            for (int k = 0; k < 4; ++k) g.push_back(static_cast<uint8_t>(v >> (8 * k)));
        };
        put(2);
        put(static_cast<uint32_t>(20 + text.size() + 8 + (type == 0x004E4942u ? 0 : 4)));
        put(static_cast<uint32_t>(text.size()));
        put(0x4E4F534Au);
        g.insert(g.end(), text.begin(), text.end());
        put(type == 0x004E4942u ? 0 : 4);
        put(type);
        if (type != 0x004E4942u) put(0xDEADBEEF);
        Result r;
        EXPECT_TRUE(ivm::importGltf("e.glb", g, &r.mesh, &r.error)) << std::hex << type << ": " << r.error;
        EXPECT_EQ(r.mesh.triangleCount(), 1u);
    }
}

TEST(GltfSynthetic, BrokenDracoData) {
    Result r;
    EXPECT_FALSE(ivm::importDraco("x.drc", bytesOf("DRACO"), &r.mesh, &r.error));
    EXPECT_FALSE(r.error.empty());
    EXPECT_FALSE(ivm::importDraco("x.drc", {}, &r.mesh, &r.error));
    EXPECT_FALSE(r.error.empty());
}

TEST(GltfShared, TruncatedRealFilesFailCleanly) {
    REQUIRE_SHARED();
    for (const char* f : {"draco/cube_att.drc", "draco/car.drc", "draco/Box_Draco.glb", "gltf/Box.glb"}) {
        SCOPED_TRACE(f);
        const std::vector<uint8_t> bytes = readBytes(kShared / f);
        const size_t step = std::max<size_t>(1, bytes.size() / 97);
        for (size_t n = 0; n < bytes.size(); n += step) {
            std::vector<uint8_t> cut(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(n));
            Result r;
            const bool ok = ivm::looksLikeDraco(bytes) ? ivm::importDraco(f, cut, &r.mesh, &r.error)
                                                       : ivm::importGltf(f, cut, &r.mesh, &r.error);
            if (!ok) EXPECT_FALSE(r.error.empty()) << n;
            else expectValid(r.mesh);
        }
    }
}

// The readers keep no global state: batch conversion may call them from several threads.
TEST(GltfShared, ConcurrentImportsAgree) {
    REQUIRE_SHARED();
    const char* files[] = {"scan/Duck.glb", "draco/Box_Draco.glb", "draco/car.drc", "gltf/SimpleMeshes.gltf"};
    std::vector<Result> first;
    for (const char* f : files) first.push_back(importFile(kShared / f));
    std::vector<std::vector<Result>> got(4);
    std::vector<std::thread> threads;
    for (size_t t = 0; t < got.size(); ++t)
        threads.emplace_back([&, t] {
            for (const char* f : files) got[t].push_back(importFile(kShared / f));
        });
    for (std::thread& t : threads) t.join();
    for (const auto& run : got)
        for (size_t i = 0; i < first.size(); ++i) {
            EXPECT_TRUE(run[i].ok) << files[i] << ": " << run[i].error;
            EXPECT_EQ(run[i].mesh.positions, first[i].mesh.positions) << files[i];
            EXPECT_EQ(run[i].mesh.indices, first[i].mesh.indices) << files[i];
        }
}

// Debian's assimp-testmodels: each file either imports or fails with a message; none crashes.
TEST(GltfSmoke, AssimpTestModels) {
    size_t files = 0, imported = 0;
    for (const char* root : {"/usr/share/assimp/models/glTF2", "/usr/share/assimp/models/glTF"}) {
        if (!fs::is_directory(root)) continue;
        for (const auto& e : fs::recursive_directory_iterator(root)) {
            const std::string ext = e.path().extension().string();
            if (!e.is_regular_file() || (ext != ".gltf" && ext != ".glb")) continue;
            SCOPED_TRACE(e.path().string());
            ++files;
            const Result r = importFile(e.path());
            if (r.ok) {
                ++imported;
                EXPECT_GT(r.mesh.triangleCount(), 0u);
                expectValid(r.mesh);
            } else {
                EXPECT_FALSE(r.error.empty());
            }
        }
    }
    if (files == 0) GTEST_SKIP() << "assimp-testmodels not installed";
    RecordProperty("files", static_cast<int>(files));
    RecordProperty("imported", static_cast<int>(imported));
    EXPECT_GT(imported, 0u);
}
