// import/import.cpp, obj.cpp, stl.cpp: format sniffing, the readers, triangulation, and the real
// files of ../shared/meshes (counts against its manifest.json) and Debian's assimp test models.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include <nlohmann/json.hpp>

#include "support/temp_dir.h"
#include "convert.h"
#include "import/import.h"
#include "writer.h"

namespace fs = std::filesystem;

namespace {

const fs::path kShared = IVM_SHARED_MESHES_DIR;

using ivm::test::TempDir;

struct Imported {
    bool ok;
    std::string error;
    ivm::SourceMesh mesh;
};

Imported importPath(const std::string& path) {
    Imported r;
    r.ok = ivm::importMesh(path, &r.mesh, &r.error);
    return r;
}

Imported importText(const TempDir& dir, const std::string& name, const std::string& text) {
    return importPath(dir.write(name, text));
}

ivm::MeshFormat sniff(const std::string& bytes, const std::string& ext = "") {
    return ivm::sniffFormat(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), bytes.size(), ext);
}

std::string binaryStl(uint32_t facets, const char* header_start) {
    std::string b(84 + 50ull * facets, '\0');
    std::memcpy(&b[0], header_start, std::strlen(header_start));
    std::memcpy(&b[80], &facets, 4);
    for (uint32_t f = 0; f < facets; ++f) {
        const float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, static_cast<float>(f)};
        std::memcpy(&b[84 + 50ull * f + 12], v, 36);
    }
    return b;
}

// |area vector| / 2 of a triangle from SourceMesh positions.
double triangleArea(const ivm::SourceMesh& m, size_t t) {
    const double* a = &m.positions[3ull * m.indices[3 * t]];
    const double* b = &m.positions[3ull * m.indices[3 * t + 1]];
    const double* c = &m.positions[3ull * m.indices[3 * t + 2]];
    const double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    return 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
}

// Signed area (z component) of a triangle in the xy plane.
double signedAreaXY(const std::vector<double>& pos, const uint32_t* t) {
    const double* a = &pos[3ull * t[0]];
    const double* b = &pos[3ull * t[1]];
    const double* c = &pos[3ull * t[2]];
    return 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
}

double polygonAreaXY(const std::vector<double>& pos, const std::vector<uint32_t>& poly) {
    double a = 0;
    for (size_t i = 0; i < poly.size(); ++i) {
        const double* p = &pos[3ull * poly[i]];
        const double* q = &pos[3ull * poly[(i + 1) % poly.size()]];
        a += p[0] * q[1] - q[0] * p[1];
    }
    return 0.5 * a;
}

bool convertsAndValidates(const ivm::SourceMesh& mesh, std::string* error) {
    ivm::ConvertSettings settings;
    ivm::PreparedMesh prepared;
    ivm::ConvertStats stats;
    if (!ivm::prepareMesh(mesh, settings, &prepared, &stats, error)) return false;
    const std::vector<uint8_t> bytes = ivm::serializeIvm(prepared, error);
    if (bytes.empty()) return false;
    ivm_file file;
    if (ivm_parse(bytes.data(), bytes.size(), &file, nullptr) != IVM_OK) return false;
    return ivm_validate(&file, IVM_CHECK_ALL, nullptr) == IVM_OK && file.triangle_count == mesh.triangleCount();
}

}  // namespace

// ---- sniffing ----------------------------------------------------------------------------------

TEST(Sniff, FormatsFromBytes) {
    EXPECT_EQ(sniff(""), ivm::MeshFormat::kEmpty);
    EXPECT_EQ(sniff("ply\nformat ascii 1.0\n"), ivm::MeshFormat::kPly);
    EXPECT_EQ(sniff("OFF\n3 1 0\n"), ivm::MeshFormat::kOff);
    EXPECT_EQ(sniff("# comment\nCOFF\n3 1 0\n"), ivm::MeshFormat::kOff);
    EXPECT_EQ(sniff("solid x\nfacet normal 0 0 1\n"), ivm::MeshFormat::kStlAscii);
    EXPECT_EQ(sniff("# obj\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"), ivm::MeshFormat::kObj);
    EXPECT_EQ(sniff("\xEF\xBB\xBFv 0 0 0\nf 1 1 1\n"), ivm::MeshFormat::kObj);
    EXPECT_EQ(sniff("{\"asset\": {\"version\": \"2.0\"}}"), ivm::MeshFormat::kGltf);
    EXPECT_EQ(sniff(std::string("glTF\x02\0\0\0", 8)), ivm::MeshFormat::kGlb);
    EXPECT_EQ(sniff("DRACO\x02\x02"), ivm::MeshFormat::kDraco);
    EXPECT_EQ(sniff(std::string("\x7f" "ELF\x02\x01\x01\0\0\0", 10)), ivm::MeshFormat::kUnknown);
    EXPECT_EQ(sniff("hello world, this is not a mesh\n"), ivm::MeshFormat::kUnknown);
}

TEST(Sniff, BinaryStlWhoseHeaderSaysSolid) {
    EXPECT_EQ(sniff(binaryStl(3, "solid but binary")), ivm::MeshFormat::kStlBinary);
    EXPECT_EQ(sniff(binaryStl(1, "")), ivm::MeshFormat::kStlBinary);
}

TEST(Sniff, ExtensionOnlyBreaksTies) {
    const std::string comments = "# only comments here\n# nothing else\n";
    EXPECT_EQ(sniff(comments, "obj"), ivm::MeshFormat::kObj);
    EXPECT_EQ(sniff(comments, "stl"), ivm::MeshFormat::kStlAscii);
    EXPECT_EQ(sniff(comments, ""), ivm::MeshFormat::kUnknown);
    // Content wins over a wrong extension.
    EXPECT_EQ(sniff("OFF\n3 1 0\n", "obj"), ivm::MeshFormat::kOff);
    EXPECT_EQ(sniff("v 0 0 0\nf 1 1 1\n", "stl"), ivm::MeshFormat::kObj);
}

// ---- readers -----------------------------------------------------------------------------------

TEST(Import, ObjPolygonsLinesPointsAndNegativeIndices) {
    TempDir dir("import_test");
    const Imported r = importText(dir, "a.obj",
                                  "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                  "f 1 2 3 4\n"      // quad: 2 triangles
                                  "f -4 -3 -2\n"     // relative: 1 2 3
                                  "f 1 2\n"          // a line
                                  "f 3\n"            // a point
                                  "l 1 2 3\n"        // two line segments
                                  "p 4\n"            // a point
                                  "f 1/1/1 2//1 \\\n 3\n");  // continued line, attribute refs
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 4u);
    EXPECT_EQ(r.mesh.skipped_lines, 3u);
    EXPECT_EQ(r.mesh.skipped_points, 2u);
    ASSERT_EQ(r.mesh.source_face.size(), 4u);
    EXPECT_EQ(r.mesh.source_face[0], 0u);
    EXPECT_EQ(r.mesh.source_face[1], 0u);
    EXPECT_EQ(r.mesh.source_face[2], 1u);
    EXPECT_EQ(r.mesh.source_face[3], 2u);  // the face list counts kept faces only
    EXPECT_EQ(std::vector<uint32_t>(r.mesh.indices.begin() + 6, r.mesh.indices.begin() + 9),
              (std::vector<uint32_t>{0, 1, 2}));
}

TEST(Import, ObjKeepsRepeatedCornersAndBadNumbers) {
    TempDir dir("import_test");
    // A malformed coordinate becomes NaN; the vertex keeps its place, so later indices stay right.
    const Imported r = importText(dir, "b.obj", "v 0 0 0\nv 3.1+e2 0 0\nv 0 1 0\nv 1 1 0\nf 1 3 4\nf 1 1 3\n");
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.vertexCount(), 4u);
    EXPECT_TRUE(std::isnan(r.mesh.positions[3]));
    EXPECT_EQ(r.mesh.positions[9], 1.0);
    ASSERT_EQ(r.mesh.triangleCount(), 2u);
    EXPECT_EQ(r.mesh.indices[3], 0u);
    EXPECT_EQ(r.mesh.indices[4], 0u);  // repeated corner kept: the clean stage flags it
}

TEST(Import, ObjNormalsPerVertexWhenConsistent) {
    TempDir dir("import_test");
    Imported r = importText(dir, "n.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n");
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.normals.size(), 9u);
    EXPECT_EQ(r.mesh.normals[2], 1.f);
    // Two different normals on one vertex: a per-vertex array cannot say that, so none is kept.
    r = importText(dir, "n2.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nvn 0 1 0\nf 1//1 2//1 3//1\nf 2//2 4//2 3//2\n");
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_TRUE(r.mesh.normals.empty());
}

TEST(Import, ClearErrors) {
    TempDir dir("import_test");
    Imported r = importText(dir, "empty.obj", "");
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("empty"), std::string::npos) << r.error;
    r = importText(dir, "garbage.bin", std::string("\x01\x02\x03\x04\x05\0\0\0garbage", 15));
    EXPECT_FALSE(r.ok);
    EXPECT_EQ(r.error, "not a mesh file: unrecognised bytes");
    r = importText(dir, "lines.obj", "v 0 0 0\nv 1 0 0\nl 1 2\n");
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("no triangles"), std::string::npos) << r.error;
    r = importText(dir, "zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("index 0"), std::string::npos) << r.error;
    r = importText(dir, "range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("vertex 9"), std::string::npos) << r.error;
    r = importText(dir, "bad.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n");
    EXPECT_FALSE(r.ok);
    EXPECT_FALSE(r.error.empty());
    r = importPath(fs::temp_directory_path().string());
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("directory"), std::string::npos) << r.error;
    r = importPath((fs::temp_directory_path() / "ivm_no_such_file.obj").string());
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("cannot open"), std::string::npos) << r.error;
    r = importText(dir, "broken.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid\n");
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("2 vertices"), std::string::npos) << r.error;
}

TEST(Import, StlAsciiAndBinaryKeepEveryFacet) {
    TempDir dir("import_test");
    // Facet 2 collapses (two equal corners): OpenMesh's STL reader would drop it; we keep it.
    const std::string ascii =
        "solid t\n"
        " facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   vertex 0 1 0\n  endloop\n endfacet\n"
        " facet normal 0 0 1\n  outer loop\n   vertex 1 0 0\n   vertex 1 1 0\n   vertex 0 1 0\n  endloop\n endfacet\n"
        " facet normal 0 0 1\n  outer loop\n   vertex 1 0 0\n   vertex 1 0 0\n   vertex 0 1 0\n  endloop\n endfacet\n"
        "endsolid t\n";
    Imported r = importText(dir, "a.stl", ascii);
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 3u);
    EXPECT_EQ(r.mesh.vertexCount(), 4u);  // bit-identical corners welded
    EXPECT_EQ(r.mesh.indices[6], r.mesh.indices[7]);
    r = importText(dir, "b.stl", binaryStl(5, "solid looks ascii but is not"));
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 5u);
    EXPECT_EQ(r.mesh.positions.size(), 3u * r.mesh.vertexCount());
}

TEST(Import, GltfIsRecognised) {
    TempDir dir("import_test");
    const Imported r = importText(dir, "x.gltf", "{\"asset\": {\"version\": \"2.0\"}}");
    EXPECT_FALSE(r.ok);  // no meshes in it, whether or not a glTF reader is linked
    EXPECT_FALSE(r.error.empty());
}

// ---- triangulation -----------------------------------------------------------------------------

TEST(Triangulate, ConcaveStarKeepsAreaAndOrientation) {
    // A 10-pointed star in the plane z = 2, both windings.
    std::vector<double> pos;
    std::vector<uint32_t> poly;
    for (int i = 0; i < 20; ++i) {
        const double a = 2 * M_PI * i / 20, r = i % 2 ? 0.4 : 1.0;
        pos.insert(pos.end(), {r * std::cos(a), r * std::sin(a), 2.0});
        poly.push_back(static_cast<uint32_t>(i));
    }
    for (int winding = 0; winding < 2; ++winding) {
        if (winding) std::reverse(poly.begin(), poly.end());
        std::vector<uint32_t> tris;
        EXPECT_TRUE(ivm::triangulatePolygon(poly.data(), poly.size(), pos.data(), &tris));
        ASSERT_EQ(tris.size(), 3u * 18);
        const double area = polygonAreaXY(pos, poly);
        double sum = 0;
        for (size_t t = 0; t < 18; ++t) {
            const double a = signedAreaXY(pos, &tris[3 * t]);
            EXPECT_GT(a * area, 0) << "triangle " << t << " flipped";
            sum += a;
        }
        EXPECT_NEAR(sum, area, 1e-12 * std::fabs(area));
    }
}

TEST(Triangulate, DegenerateFallsBackToFan) {
    const std::vector<double> pos = {0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0};  // all collinear
    const std::vector<uint32_t> poly = {0, 1, 2, 3};
    std::vector<uint32_t> tris;
    EXPECT_FALSE(ivm::triangulatePolygon(poly.data(), poly.size(), pos.data(), &tris));
    EXPECT_EQ(tris.size(), 6u);
}

// ---- real files ----------------------------------------------------------------------------------

TEST(RealFiles, TwoCubesAndSpider) {
    if (!fs::exists(kShared)) GTEST_SKIP() << "no " << kShared;
    Imported r = importPath((kShared / "nonmanifold/twocubes.obj").string());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 23u);
    r = importPath((kShared / "degenerate/Spider_binary.stl").string());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.triangleCount(), 1368u);
}

TEST(RealFiles, ConcavePolygonAreaIsPolygonArea) {
    if (!fs::exists(kShared)) GTEST_SKIP() << "no " << kShared;
    const Imported r = importPath((kShared / "planar/concave_polygon.obj").string());
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.triangleCount(), 64u);
    EXPECT_EQ(r.mesh.fan_polygons, 0u);
    // The polygon's area from its corners (Newell), read straight from the file.
    std::ifstream f(kShared / "planar/concave_polygon.obj");
    std::string line;
    std::vector<uint32_t> corners;
    while (std::getline(f, line))
        if (line.rfind("f ", 0) == 0) {
            std::istringstream in(line.substr(2));
            std::string tok;
            while (in >> tok) corners.push_back(static_cast<uint32_t>(std::stoul(tok.substr(0, tok.find('/'))) - 1));
        }
    ASSERT_EQ(corners.size(), 66u);
    double n[3] = {0, 0, 0};
    for (size_t i = 0; i < corners.size(); ++i) {
        const double* a = &r.mesh.positions[3ull * corners[i]];
        const double* b = &r.mesh.positions[3ull * corners[(i + 1) % corners.size()]];
        n[0] += (a[1] - b[1]) * (a[2] + b[2]);
        n[1] += (a[2] - b[2]) * (a[0] + b[0]);
        n[2] += (a[0] - b[0]) * (a[1] + b[1]);
    }
    const double polygon_area = 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    double sum = 0;
    for (size_t t = 0; t < r.mesh.triangleCount(); ++t) sum += triangleArea(r.mesh, t);
    EXPECT_NEAR(sum, polygon_area, 1e-9 * polygon_area);
}

// Every OBJ/OFF/PLY/STL file of the manifest: the triangle count of its independent reader, or a
// clear error for the files listed (malformed on purpose). Box.ply (CR-only header) and cow.ply
// (tristrips) are read by our PLY reader (ply.cpp) and counted like the rest.
TEST(RealFiles, ManifestTriangleCounts) {
    if (!fs::exists(kShared / "manifest.json")) GTEST_SKIP() << "no " << kShared;
    std::ifstream f(kShared / "manifest.json");
    const nlohmann::json manifest = nlohmann::json::parse(f);
    const std::set<std::string> expected_failures = {
        "robustness/empty.ply",         // empty
        "robustness/index0.obj",        // OBJ index 0
        "robustness/index901.obj",      // index beyond the vertices
        "robustness/invalid.off",       // index beyond the vertices
        "robustness/malformed.obj",     // OBJ index 0
        "robustness/point_cloud_test_pos.ply",  // no faces
    };
    const bool slow = std::getenv("IVM_SLOW_TESTS") != nullptr;
    size_t checked = 0;
    std::set<std::string> failed;
    for (const auto& entry : manifest) {
        if (!entry.contains("files") || entry["files"].empty()) continue;
        const std::string file = entry["files"][0]["file"];
        std::string ext = fs::path(file).extension().string();
        std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
        if (ext != ".obj" && ext != ".off" && ext != ".ply" && ext != ".stl") continue;
        const auto& stats = entry["stats"];
        if (!slow && stats.contains("triangles") && stats["triangles"].is_number() && stats["triangles"].get<uint64_t>() > 200000)
            continue;  // dragon_vrip.ply (871k): IVM_SLOW_TESTS=1 includes it
        const Imported r = importPath((kShared / file).string());
        ++checked;
        if (!r.ok) {
            EXPECT_FALSE(r.error.empty()) << file;
            failed.insert(file);
            continue;
        }
        ASSERT_TRUE(stats.contains("triangles") && stats["triangles"].is_number()) << file;
        EXPECT_EQ(r.mesh.triangleCount(), stats["triangles"].get<uint64_t>()) << file;
        std::string error;
        EXPECT_TRUE(convertsAndValidates(r.mesh, &error)) << file << ": " << error;
    }
    EXPECT_EQ(failed, expected_failures);
    EXPECT_GE(checked, 50u);
}

// Debian's assimp-testmodels (valid and deliberately broken files): every file of a format we read
// has its outcome listed in tests/data/assimp_models_expected.tsv (relative path, then "triangles N"
// when it converts to a valid file, or "fails" when it is refused with a message). Nothing crashes,
// and any change of outcome shows up here. After a deliberate change, rerun with
// IVM_UPDATE_EXPECTED=1 and review the diff of that file.
TEST(RealFiles, AssimpModelsHaveTheirListedOutcome) {
    const fs::path root = "/usr/share/assimp/models";
    if (!fs::exists(root)) GTEST_SKIP() << "no " << root;
    std::vector<fs::path> paths;
    for (const auto& e : fs::recursive_directory_iterator(root)) {
        if (!e.is_regular_file()) continue;
        std::string ext = e.path().extension().string();
        std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
        const bool ours = ext == ".obj" || ext == ".off" || ext == ".ply" || ext == ".stl" || ext == ".gltf" ||
                          ext == ".glb" || ext == ".drc";
        if (ours && fs::file_size(e.path()) <= (8u << 20)) paths.push_back(e.path());
    }
    std::sort(paths.begin(), paths.end());
    std::string outcomes;
    size_t converted = 0;
    for (const fs::path& p : paths) {
        const Imported r = importPath(p.string());
        std::string outcome = "fails";
        if (r.ok) {
            std::string error;
            if (convertsAndValidates(r.mesh, &error)) {
                outcome = "triangles " + std::to_string(r.mesh.triangleCount());
                ++converted;
            } else {
                EXPECT_FALSE(error.empty()) << p;
            }
        } else {
            EXPECT_FALSE(r.error.empty()) << p;
        }
        outcomes += fs::relative(p, root).string() + "\t" + outcome + "\n";
    }
    const std::string expected_path = std::string(IVM_SOURCE_DIR) + "/tests/data/assimp_models_expected.tsv";
    if (const char* update = std::getenv("IVM_UPDATE_EXPECTED"); update && *update == '1') {
        std::ofstream(expected_path, std::ios::binary) << outcomes;
        GTEST_SKIP() << "rewrote " << expected_path;
    }
    std::ifstream in(expected_path, std::ios::binary);
    ASSERT_TRUE(in) << "missing " << expected_path;
    std::map<std::string, std::string> want, got;
    const auto parse = [](std::istream& lines, std::map<std::string, std::string>* out) {
        std::string line;
        while (std::getline(lines, line)) {
            const size_t tab = line.find('\t');
            if (tab != std::string::npos) (*out)[line.substr(0, tab)] = line.substr(tab + 1);
        }
    };
    parse(in, &want);
    std::istringstream now(outcomes);
    parse(now, &got);
    for (const auto& [file, outcome] : want) {
        const auto it = got.find(file);
        if (it == got.end()) ADD_FAILURE() << file << ": listed but not found";
        else EXPECT_EQ(it->second, outcome) << file;
    }
    for (const auto& [file, outcome] : got)
        if (!want.count(file)) ADD_FAILURE() << file << ": not listed (" << outcome << ")";
    EXPECT_GT(paths.size(), 80u);
    EXPECT_GT(converted, paths.size() / 2);
}

// Truncated and byte-damaged copies of small files of every format: each imports or fails with a
// message, and never crashes or hangs (OpenMesh's OFF/PLY readers did both before the pre-checks).
TEST(RealFiles, DamagedCopiesFailCleanly) {
    const std::vector<fs::path> sources = {
        "/usr/share/assimp/models/PLY/cube.ply",        "/usr/share/assimp/models/PLY/cube_binary.ply",
        "/usr/share/assimp/models/PLY/issue623.ply",    "/usr/share/assimp/models/OFF/Cube.off",
        kShared / "nonmanifold/twocubes.obj",           kShared / "robustness/triangle_with_two_solids.stl",
        kShared / "nonmanifold/overlapping_triangles.off"};
    TempDir dir("import_test");
    std::mt19937 rng(5);
    size_t tried = 0;
    for (const fs::path& src : sources) {
        if (!fs::exists(src)) continue;
        std::ifstream f(src, std::ios::binary);
        const std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
        for (int cut = 0; cut < 40; ++cut) {
            std::string damaged = bytes.substr(0, bytes.size() * cut / 40);
            if (cut % 3 == 1 && !damaged.empty())
                for (int k = 0; k < 5; ++k) damaged[rng() % damaged.size()] = static_cast<char>(rng());
            const Imported r = importText(dir, "damaged" + src.extension().string(), damaged);
            ++tried;
            if (!r.ok) {
                EXPECT_FALSE(r.error.empty()) << src << " cut " << cut;
                continue;
            }
            std::string error;
            ivm::PreparedMesh prepared;
            ivm::ConvertStats stats;
            if (!ivm::prepareMesh(r.mesh, {}, &prepared, &stats, &error)) EXPECT_FALSE(error.empty());
        }
    }
    if (tried == 0) GTEST_SKIP() << "no sample files";
}
