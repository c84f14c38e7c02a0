// import/off.cpp: the ascii OFF reader on OFF files built here (every keyword variant, comments,
// records continued on the next line, colours, damaged data) and on the real OFF files: float64
// coordinates arrive unrounded, which OpenMesh's reader (float32) did not give.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <unistd.h>
#include <vector>

#include "convert.h"
#include "import/import.h"
#include "support/face_reader.h"

namespace fs = std::filesystem;

namespace {

const fs::path kShared = IVM_SHARED_MESHES_DIR;

using Read = ivm::test::FaceRead;
using ivm::test::face;

Read readOff(const std::string& bytes) { return ivm::test::readFaces(ivm::readOff, bytes); }

TEST(ImportOff, Float64CoordinatesAreKept) {
    // 758318.60 is not a float32 (its nearest is 758318.625): the double must arrive as parsed.
    const Read r = readOff("OFF\n3 1 0\n758318.60 379919.16 211.76\n758317.60 379915.36 208.79\n"
                           "758316.1 379919.0000001 210\n3 0 1 2\n");
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.positions.size(), 9u);
    EXPECT_EQ(r.mesh.positions[0], 758318.60);
    EXPECT_EQ(r.mesh.positions[1], 379919.16);
    EXPECT_EQ(r.mesh.positions[7], 379919.0000001);
    EXPECT_NE(r.mesh.positions[0], static_cast<double>(static_cast<float>(758318.60)));
    EXPECT_EQ(face(r.faces, 0), (std::vector<uint32_t>{0, 1, 2}));
}

TEST(ImportOff, KeywordVariants) {
    // Normals, colours (rgba ints, rgb floats, a colour-map index), texture coordinates, homogeneous
    // coordinates, an explicit dimension, the counts on the keyword's line, and comments anywhere.
    Read r = readOff("NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0.6 0.8\n3 0 1 2\n");
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.normals.size(), 9u);
    EXPECT_FLOAT_EQ(r.mesh.normals[7], 0.6f);
    EXPECT_TRUE(r.mesh.texcoords.empty());

    r = readOff("COFF 3 1 0\n0 0 0 192 192 192 255\n1 0 0 0.5 0.5 0.5\n0 1 0 7\n3 0 1 2 255 0 0\n");
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.positions, (std::vector<double>{0, 0, 0, 1, 0, 0, 0, 1, 0}));
    EXPECT_EQ(face(r.faces, 0), (std::vector<uint32_t>{0, 1, 2}));

    r = readOff("STOFF\n3 1 0\n0 0 0 0.25 0.5\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n");
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.texcoords.size(), 6u);
    EXPECT_EQ(r.mesh.texcoords[0], 0.25f);
    EXPECT_EQ(r.mesh.texcoords[1], 0.5f);

    r = readOff("STCNOFF\n3 1 0\n0 0 0 0 0 1 1 0 0 1 0.25 0.75\n1 0 0 0 0 1 1 1 1 1 1 0\n0 1 0 0 0 1 0 0 0 1 0 1\n3 0 1 2\n");
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_EQ(r.mesh.texcoords.size(), 6u);
    EXPECT_EQ(r.mesh.texcoords[1], 0.75f);
    EXPECT_EQ(r.mesh.normals.size(), 9u);

    r = readOff("4OFF\n3 1 0\n2 4 6 2\n1 0 0 1\n0 1 0 0.5\n3 0 1 2\n");
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.positions, (std::vector<double>{1, 2, 3, 1, 0, 0, 0, 2, 0}));

    r = readOff("nOFF\n3\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.vertexCount(), 3u);
    r = readOff("nOFF\n4\n3 1 0\n0 0 0 0\n1 0 0 0\n0 1 0 0\n3 0 1 2\n");
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("dimension 4"), std::string::npos) << r.error;

    r = readOff("# made by hand\nOFF # keyword\n\n4 2 0 # counts\n0 0 0\n# a comment line\n1 0 0\n1 1 0\n0 1 0\n"
                "3 0 1 2\n\n3 0 2 3 # second\n");
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.faces.faceCount(), 2u);
    EXPECT_EQ(face(r.faces, 1), (std::vector<uint32_t>{0, 2, 3}));
}

TEST(ImportOff, RecordsMayContinueOnTheNextLine) {
    const Read r = readOff("OFF\n4 1 0\n0 0\n0\n1 0 0\n1 1 0 0 1 0\n0 1 0\n5\n0 1\n2 3\n0\n");
    ASSERT_TRUE(r.ok) << r.error;
    // The first vertex spans two lines; the third's line holds 6 numbers, whose last 3 are never
    // taken for the next vertex (extra numbers on a vertex's line are colour).
    EXPECT_EQ(r.mesh.positions, (std::vector<double>{0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0}));
    EXPECT_EQ(face(r.faces, 0), (std::vector<uint32_t>{0, 1, 2, 3, 0}));
}

TEST(ImportOff, PolygonsPointsAndLinesReachTheImporter) {
    fs::path dir = fs::temp_directory_path() / ("ivm_import_off_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    const fs::path p = dir / "mixed.off";
    std::ofstream(p) << "OFF\n5 4 0\n0 0 0\n2 0 0\n2 2 0\n1 1 0\n0 2 0\n5 0 1 2 3 4\n1 0\n2 0 1\n0\n";
    ivm::SourceMesh mesh;
    std::string error;
    ASSERT_TRUE(ivm::importMesh(p.string(), &mesh, &error)) << error;
    EXPECT_EQ(mesh.triangleCount(), 3u);  // the concave pentagon, ear-clipped
    EXPECT_EQ(mesh.skipped_points, 1u);
    EXPECT_EQ(mesh.skipped_lines, 1u);
    EXPECT_EQ(mesh.polygons, 1u);
    fs::remove_all(dir);
}

TEST(ImportOff, DamagedDataFailsWithAMessage) {
    const struct {
        const char* bytes;
        const char* message;
    } cases[] = {
        {"OFF\n", "lacks its vertex, face and edge counts"},
        // Records are free-form: a missing edge count takes the first vertex's x, and the data runs out.
        {"OFF\n3 1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "ends early: face 0 of 1"},
        {"OFF\n-3 1 0\n", "lacks its vertex, face and edge counts"},
        {"OFF\n353535235358 6 0\n0 0 0\n", "claims 353535235358 vertices, more than the"},
        {"OFF\n3 99999 0\n0 0 0\n1 0 0\n0 1 0\n", "claims 99999 faces"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n", "ends early: vertex 2 of 3"},
        {"OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "ends early: face 1 of 2"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n", "claims 3 corners, more than the rest"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1     \n", "ends early: face 0 of 1"},
        {"OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n", "vertex 1 holds a token that is not a number: 'x'"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "face 0 uses vertex index 7, outside the 3 vertices"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", "face 0 uses vertex index -1"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n", "not an integer: '1.5'"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\nthree 0 1 2\n", "starts with 'three', not a corner count"},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4000000000 0 1 2\n", "claims 4000000000 corners"},
        {"nOFF\nx\n", "lacks its dimension"},
    };
    for (const auto& c : cases) {
        const Read r = readOff(c.bytes);
        EXPECT_FALSE(r.ok) << c.bytes;
        EXPECT_NE(r.error.find(c.message), std::string::npos) << c.bytes << "\ngot: " << r.error;
    }
}

TEST(ImportOff, NonFiniteAndOutOfRangeNumbersAreKept) {
    const Read r = readOff("OFF\n3 1 0\nnan 0 0\n1e400 0 0\n-1e-400 1 inf\n3 0 1 2\n");
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_TRUE(std::isnan(r.mesh.positions[0]));
    EXPECT_EQ(r.mesh.positions[3], HUGE_VAL);
    EXPECT_EQ(r.mesh.positions[6], 0.0);
    EXPECT_TRUE(std::signbit(r.mesh.positions[6]));
    EXPECT_EQ(r.mesh.positions[8], HUGE_VAL);
}

TEST(ImportOff, BinaryIsTold) {
    EXPECT_TRUE(ivm::offIsBinary("OFF BINARY\n"));
    EXPECT_TRUE(ivm::offIsBinary("# c\nCOFF BINARY\n"));
    EXPECT_FALSE(ivm::offIsBinary("OFF\nBINARY\n"));
    EXPECT_FALSE(ivm::offIsBinary("OFF 3 1 0\n"));
}

// The real OFF file with float64 digits: every coordinate equals its decimal text parsed as a double.
TEST(ImportOff, FarOriginPlanarKeepsItsDigits) {
    const fs::path p = kShared / "far_origin" / "planar.off";
    if (!fs::exists(p)) GTEST_SKIP() << "no " << p;
    ivm::SourceMesh mesh;
    std::string error;
    ASSERT_TRUE(ivm::importMesh(p.string(), &mesh, &error)) << error;
    std::ifstream f(p);
    std::string keyword;
    size_t vertices, faces, edges;
    f >> keyword >> vertices >> faces >> edges;
    ASSERT_EQ(mesh.vertexCount(), vertices);
    size_t not_float32 = 0;
    for (size_t i = 0; i < 3 * vertices; ++i) {
        std::string text;
        f >> text;
        const double parsed = std::strtod(text.c_str(), nullptr);
        EXPECT_EQ(mesh.positions[i], parsed) << text;
        not_float32 += parsed != static_cast<double>(static_cast<float>(parsed));
    }
    EXPECT_GT(not_float32, 0u);  // the file really has digits float32 would lose
}

}  // namespace
