// import/ply.cpp: the PLY reader on PLY files built here (ascii, both binary byte orders, doubles,
// tristrips, unknown elements, CR-only headers, damaged data) and on the real PLY files of
// ../shared/meshes (triangle counts of its manifest).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "support/temp_dir.h"
#include "convert.h"
#include "import/import.h"
#include "support/face_reader.h"

namespace fs = std::filesystem;

namespace {

const fs::path kShared = IVM_SHARED_MESHES_DIR;

using Read = ivm::test::FaceRead;
using ivm::test::face;

Read readPly(const std::string& bytes) { return ivm::test::readFaces(ivm::readPly, bytes); }

// Binary data in either byte order.
class Bytes {
public:
    explicit Bytes(bool big) : big_(big) {}
    template <typename T>
    Bytes& put(T v) {
        char b[sizeof(T)];
        std::memcpy(b, &v, sizeof(T));
        if (big_) std::reverse(b, b + sizeof(T));
        s_.append(b, sizeof(T));
        return *this;
    }
    const std::string& str() const { return s_; }

private:
    bool big_;
    std::string s_;
};

using ivm::test::TempDir;

const char* const kSquareAscii =
    "ply\n"
    "format ascii 1.0\n"
    "comment a unit square and a triangle\n"
    "obj_info made by hand\n"
    "element vertex 5\n"
    "property float x\n"
    "property float y\n"
    "property float z\n"
    "property float nx\n"
    "property float ny\n"
    "property float nz\n"
    "property float s\n"
    "property float t\n"
    "element face 2\n"
    "property list uchar int vertex_indices\n"
    "end_header\n"
    "0 0 0 0 0 1 0 0\n"
    "1 0 0 0 0 1 1 0\n"
    "1 1 0 0 0 1 1 1\n"
    "0 1 0 0 0 1 0 1\n"
    "0.5 0.5 1 0 0 1 0.5 0.5\n"
    "4 0 1 2 3\n"
    "3 0 1 4\n";

TEST(Ply, AsciiFacesNormalsTexcoords) {
    const Read r = readPly(kSquareAscii);
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.vertexCount(), 5u);
    ASSERT_EQ(r.faces.faceCount(), 2u);
    EXPECT_EQ(face(r.faces, 0), (std::vector<uint32_t>{0, 1, 2, 3}));
    EXPECT_EQ(face(r.faces, 1), (std::vector<uint32_t>{0, 1, 4}));
    ASSERT_EQ(r.mesh.normals.size(), 15u);
    EXPECT_EQ(r.mesh.normals[2], 1.f);
    ASSERT_EQ(r.mesh.texcoords.size(), 10u);
    EXPECT_EQ(r.mesh.texcoords[4], 1.f);
    EXPECT_EQ(r.mesh.texcoords[5], 1.f);
    EXPECT_EQ(r.mesh.positions[12], 0.5);
}

// The quad goes through importMesh's triangulation like an OBJ/OFF polygon: 2 triangles, face 0.
TEST(Ply, QuadsAndPolygonsAreTriangulated) {
    TempDir dir("import_ply_test");
    ivm::SourceMesh mesh;
    std::string error;
    ASSERT_TRUE(ivm::importMesh(dir.write("square.ply", kSquareAscii), &mesh, &error)) << error;
    EXPECT_EQ(mesh.triangleCount(), 3u);
    EXPECT_EQ(mesh.polygons, 1u);
    EXPECT_EQ(mesh.source_face, (std::vector<uint32_t>{0, 0, 1}));
    EXPECT_EQ(mesh.normals.size(), 15u);

    // A concave hexagon (an L) ear-clips into 4 triangles; a point and a line face are skipped.
    const std::string l_shape =
        "ply\nformat ascii 1.0\nelement vertex 6\nproperty double x\nproperty double y\nproperty double z\n"
        "element face 3\nproperty list uchar uint vertex_index\nend_header\n"
        "0 0 0\n2 0 0\n2 1 0\n1 1 0\n1 2 0\n0 2 0\n"
        "6 0 1 2 3 4 5\n1 3\n2 0 1\n";
    ASSERT_TRUE(ivm::importMesh(dir.write("l.ply", l_shape), &mesh, &error)) << error;
    EXPECT_EQ(mesh.triangleCount(), 4u);
    EXPECT_EQ(mesh.polygons, 1u);
    EXPECT_EQ(mesh.fan_polygons, 0u);
    EXPECT_EQ(mesh.skipped_points, 1u);
    EXPECT_EQ(mesh.skipped_lines, 1u);
    double area = 0;
    for (size_t t = 0; t < mesh.triangleCount(); ++t) {
        const double* a = &mesh.positions[3 * mesh.indices[3 * t]];
        const double* b = &mesh.positions[3 * mesh.indices[3 * t + 1]];
        const double* c = &mesh.positions[3 * mesh.indices[3 * t + 2]];
        area += 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
    }
    EXPECT_DOUBLE_EQ(area, 3.0);  // counter-clockwise kept, nothing overlaps
}

std::string binaryTriangles(bool big, bool doubles) {
    std::string h = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\nelement vertex 4\n";
    const char* t = doubles ? "float64" : "float32";
    h += std::string("property ") + t + " x\nproperty " + t + " y\nproperty " + t + " z\n";
    h += "property uint8 red\nelement face 2\nproperty list uint8 int32 vertex_indices\nproperty int16 flags\nend_header\n";
    Bytes b(big);
    const double v[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.1, 0.2, 1e-300}};
    for (const auto& p : v) {
        for (double c : p) {
            if (doubles) b.put<double>(c);
            else b.put<float>(static_cast<float>(c));
        }
        b.put<uint8_t>(200);
    }
    b.put<uint8_t>(3).put<int32_t>(0).put<int32_t>(1).put<int32_t>(2).put<int16_t>(-7);
    b.put<uint8_t>(3).put<int32_t>(0).put<int32_t>(2).put<int32_t>(3).put<int16_t>(9);
    return h + b.str();
}

TEST(Ply, BinaryLittleAndBigEndian) {
    for (bool big : {false, true}) {
        const Read r = readPly(binaryTriangles(big, false));
        ASSERT_TRUE(r.ok) << big << ": " << r.error;
        ASSERT_EQ(r.mesh.vertexCount(), 4u);
        EXPECT_EQ(r.mesh.positions[3], 1.0);
        EXPECT_EQ(r.mesh.positions[9], static_cast<double>(0.1f));  // float32 stored exactly
        ASSERT_EQ(r.faces.faceCount(), 2u);
        EXPECT_EQ(face(r.faces, 1), (std::vector<uint32_t>{0, 2, 3}));
        EXPECT_TRUE(r.mesh.normals.empty());
        EXPECT_TRUE(r.mesh.texcoords.empty());
    }
}

TEST(Ply, DoubleCoordinatesPreservedExactly) {
    for (bool big : {false, true}) {
        const Read r = readPly(binaryTriangles(big, true));
        ASSERT_TRUE(r.ok) << r.error;
        EXPECT_EQ(r.mesh.positions[9], 0.1);
        EXPECT_EQ(r.mesh.positions[10], 0.2);
        EXPECT_EQ(r.mesh.positions[11], 1e-300);
    }
    // Ascii digits go to the nearest double, whatever type the header declares.
    const Read a = readPly(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0.1 123456789.123456789 0.30000000000000004\n1e308 -2.5e-310 +7\n0 0 0\n3 0 1 2\n");
    ASSERT_TRUE(a.ok) << a.error;
    EXPECT_EQ(a.mesh.positions[0], 0.1);
    EXPECT_EQ(a.mesh.positions[1], 123456789.123456789);
    EXPECT_EQ(a.mesh.positions[2], 0.30000000000000004);
    EXPECT_EQ(a.mesh.positions[3], 1e308);
    EXPECT_EQ(a.mesh.positions[4], -2.5e-310);
    EXPECT_EQ(a.mesh.positions[5], 7.0);
}

TEST(Ply, IntegerCoordinateTypes) {
    const std::string h =
        "ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
        "property short x\nproperty uint y\nproperty char z\nelement empty_one 0\n";
    Bytes rows(false);
    rows.put<int16_t>(-3).put<uint32_t>(4000000000u).put<int8_t>(-128);
    rows.put<int16_t>(7).put<uint32_t>(1).put<int8_t>(127);
    rows.put<int16_t>(0).put<uint32_t>(0).put<int8_t>(0);
    Bytes f(false);
    f.put<uint16_t>(3).put<uint16_t>(0).put<uint16_t>(1).put<uint16_t>(2);
    const Read r = readPly(h + "element face 1\nproperty list ushort ushort vertex_indices\nend_header\n" + rows.str() + f.str());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.positions[0], -3.0);
    EXPECT_EQ(r.mesh.positions[1], 4000000000.0);
    EXPECT_EQ(r.mesh.positions[2], -128.0);
    EXPECT_EQ(r.mesh.positions[5], 127.0);
    EXPECT_EQ(face(r.faces, 0), (std::vector<uint32_t>{0, 1, 2}));
}

// Strips with -1 restarts: triangle k of a strip is (a,b,c) for even k, (b,a,c) for odd k, counted
// from the start of its strip; triangles with a repeated index are kept.
TEST(Ply, TristripsRestartAndWinding) {
    for (bool big : {false, true}) {
        Bytes b(big);
        for (int i = 0; i < 7; ++i) b.put<float>(static_cast<float>(i)).put<float>(static_cast<float>(i % 2)).put<float>(0.f);
        const std::vector<int32_t> strip = {0, 1, 2, 3, 4, -1, 2, 3, 5, 6, -1, 4, 4, 5, -1};
        b.put<int32_t>(static_cast<int32_t>(strip.size()));
        for (int32_t i : strip) b.put<int32_t>(i);
        const std::string h = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                              " 1.0\nelement tristrips 1\nproperty list int int vertex_indices\n"
                              "element vertex 7\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
        // tristrips before vertex in the file: indices are checked against the declared vertex count.
        const std::string data = b.str();
        const size_t vbytes = 7 * 12;
        const std::string reordered = data.substr(vbytes) + data.substr(0, vbytes);
        const Read r = readPly(h + reordered);
        ASSERT_TRUE(r.ok) << r.error;
        ASSERT_EQ(r.faces.faceCount(), 6u);
        EXPECT_EQ(face(r.faces, 0), (std::vector<uint32_t>{0, 1, 2}));
        EXPECT_EQ(face(r.faces, 1), (std::vector<uint32_t>{2, 1, 3}));
        EXPECT_EQ(face(r.faces, 2), (std::vector<uint32_t>{2, 3, 4}));
        EXPECT_EQ(face(r.faces, 3), (std::vector<uint32_t>{2, 3, 5}));  // winding restarts after -1
        EXPECT_EQ(face(r.faces, 4), (std::vector<uint32_t>{5, 3, 6}));
        EXPECT_EQ(face(r.faces, 5), (std::vector<uint32_t>{4, 4, 5}));  // degenerate, kept
        EXPECT_EQ(r.mesh.positions[3 * 6], 6.0);
    }
    // Ascii, several strip rows, a strip of fewer than 3 corners, uint indices with 0xFFFFFFFF.
    const Read a = readPly(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "element tristrips 2\nproperty list uint uint vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n0 1 0\n1 1 0\n"
        "6 0 1 2 3 4294967295 1\n2 2 3\n");
    ASSERT_TRUE(a.ok) << a.error;
    ASSERT_EQ(a.faces.faceCount(), 2u);
    EXPECT_EQ(face(a.faces, 1), (std::vector<uint32_t>{2, 1, 3}));
    // Through importMesh: the degenerate strip triangle reaches the mesh (the converter flags it).
    TempDir dir("import_ply_test");
    ivm::SourceMesh mesh;
    std::string error;
    ASSERT_TRUE(ivm::importMesh(dir.write("strip.ply",
                                          "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                          "property float z\nelement tristrips 1\nproperty list int int vertex_indices\n"
                                          "end_header\n0 0 0\n1 0 0\n0 1 0\n4 0 0 1 2\n"),
                                &mesh, &error))
        << error;
    EXPECT_EQ(mesh.indices, (std::vector<uint32_t>{0, 0, 1, 1, 0, 2}));
}

TEST(Ply, UnknownElementsAndListPropertiesSkipped) {
    Bytes b(false);
    // material element (before vertex): a uchar, a list of floats, a double.
    b.put<uint8_t>(1).put<uint8_t>(2).put<float>(0.5f).put<float>(0.25f).put<double>(9.0);
    for (int i = 0; i < 3; ++i) {
        b.put<float>(static_cast<float>(i == 1)).put<float>(static_cast<float>(i == 2)).put<float>(0.f);
        b.put<uint16_t>(3).put<int8_t>(1).put<int8_t>(2).put<int8_t>(3);  // list ushort char "junk"
        b.put<float>(0.5f);                                               // confidence
    }
    // face: a texcoord list before the index list, and an int after.
    b.put<uint8_t>(6);
    for (int i = 0; i < 6; ++i) b.put<float>(0.f);
    b.put<uint32_t>(3).put<uint32_t>(0).put<uint32_t>(1).put<uint32_t>(2).put<int32_t>(77);
    // edge element after the faces.
    b.put<int32_t>(0).put<int32_t>(1).put<uint8_t>(0).put<int32_t>(1).put<int32_t>(2).put<uint8_t>(0);
    const std::string h =
        "ply\nformat binary_little_endian 1.0\ncomment materials first\n"
        "element material 1\nproperty uchar id\nproperty list uint8 float32 weights\nproperty double shine\n"
        "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "property list ushort char junk\nproperty float confidence\n"
        "element face 1\nproperty list uchar float texcoord\nproperty list uint uint vertex_indices\nproperty int flags\n"
        "element edge 2\nproperty int vertex1\nproperty int vertex2\nproperty uchar red\nend_header\n";
    const Read r = readPly(h + b.str());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.positions, (std::vector<double>{0, 0, 0, 1, 0, 0, 0, 1, 0}));
    ASSERT_EQ(r.faces.faceCount(), 1u);
    EXPECT_EQ(face(r.faces, 0), (std::vector<uint32_t>{0, 1, 2}));

    // The same in ascii, with rows broken across lines and extra blanks.
    const Read a = readPly(
        "ply\nformat ascii 1.0\nelement material 1\nproperty uchar id\nproperty list uint8 float32 weights\n"
        "element vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty list int int junk\n"
        "element face 1\nproperty list uchar float texcoord\nproperty list uint uint vertex_indices\nend_header\n"
        "1 2 0.5 0.25\n0 0 0 0\n1 0 0 2 7 8\n 0\t1  0\n 1 9\n"
        "2 0 0 3 0 1 2\n\n");
    ASSERT_TRUE(a.ok) << a.error;
    EXPECT_EQ(a.mesh.positions, (std::vector<double>{0, 0, 0, 1, 0, 0, 0, 1, 0}));
    EXPECT_EQ(face(a.faces, 0), (std::vector<uint32_t>{0, 1, 2}));
}

TEST(Ply, HeaderLineEnds) {
    const std::string lf = binaryTriangles(false, false);
    const size_t end = lf.find("end_header\n") + std::strlen("end_header\n");
    const std::string header = lf.substr(0, end), data = lf.substr(end);
    for (const char* eol : {"\r", "\r\n"}) {
        std::string h;
        for (char c : header) {
            if (c == '\n') h += eol;
            else h += c;
        }
        const Read r = readPly(h + data);
        ASSERT_TRUE(r.ok) << (eol[1] ? "CRLF" : "CR") << ": " << r.error;
        EXPECT_EQ(r.faces.faceCount(), 2u);
        EXPECT_EQ(r.mesh.positions[3], 1.0);
    }
    // CR-only header whose binary data starts with a 0x0A byte: the byte is data, not a line end.
    Bytes b(false);
    b.put<uint8_t>(0x0A).put<uint8_t>(0x0D).put<uint8_t>(0x0A);
    for (int i = 0; i < 9; ++i) b.put<uint8_t>(static_cast<uint8_t>(i == 4 || i == 8));
    b.put<uint8_t>(3).put<uint8_t>(0).put<uint8_t>(1).put<uint8_t>(2);
    const Read r = readPly(
        "ply\rformat binary_little_endian 1.0\relement vertex 4\rproperty uchar x\rproperty uchar y\rproperty uchar z\r"
        "element face 1\rproperty list uchar uchar vertex_indices\rend_header\r" + b.str());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.mesh.positions, (std::vector<double>{10, 13, 10, 0, 0, 0, 0, 1, 0, 0, 0, 1}));
}

TEST(Ply, TruncatedBinaryFails) {
    const std::string full = binaryTriangles(false, false);
    ASSERT_TRUE(readPly(full).ok);
    const size_t data = full.find("end_header\n") + std::strlen("end_header\n");
    for (size_t cut = data; cut < full.size(); ++cut) {
        const Read r = readPly(full.substr(0, cut));
        EXPECT_FALSE(r.ok) << cut;
        EXPECT_FALSE(r.error.empty());
    }
    const Read r = readPly(full.substr(0, full.size() - 1));
    EXPECT_NE(r.error.find("ends early in face 1"), std::string::npos) << r.error;
    // Trailing bytes the header does not describe are an error; whitespace padding is not.
    EXPECT_FALSE(readPly(full + "xyz").ok);
    EXPECT_NE(readPly(full + "xyz").error.find("3 bytes after the last element"), std::string::npos);
    EXPECT_TRUE(readPly(full + "\n").ok);
    // Truncated ascii and text where a number belongs.
    const std::string ascii = kSquareAscii;
    EXPECT_FALSE(readPly(ascii.substr(0, ascii.size() - 4)).ok);
    const Read bad = readPly(ascii.substr(0, ascii.find("0.5 0.5 1")) + "0.5 zz 1 0 0 1 0.5 0.5\n4 0 1 2 3\n3 0 1 4\n");
    EXPECT_FALSE(bad.ok);
    EXPECT_NE(bad.error.find("vertex 4 holds 'zz'"), std::string::npos) << bad.error;
    // No end_header, no format, no 'ply'.
    EXPECT_FALSE(readPly("ply\nformat ascii 1.0\nelement vertex 3\n").ok);
    EXPECT_FALSE(readPly("ply\nelement vertex 0\nend_header\n").ok);
    EXPECT_FALSE(readPly("plyx\nformat ascii 1.0\nend_header\n").ok);
    EXPECT_FALSE(readPly("ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n0\n").ok);
}

TEST(Ply, AbsurdCountsFailFast) {
    // 5e9 vertices (beyond 32-bit indices) and 4e18 faces in a file of a few bytes: refused before anything is reserved.
    const Read v = readPly(
        "ply\nformat binary_little_endian 1.0\nelement vertex 5000000000\nproperty float x\nproperty float y\n"
        "property float z\nend_header\nabcd");
    EXPECT_FALSE(v.ok);
    EXPECT_NE(v.error.find("more than 32-bit"), std::string::npos) << v.error;
    const Read f = readPly(
        "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 4000000000000000000\nproperty list uchar int vertex_indices\nend_header\nabcd");
    EXPECT_FALSE(f.ok);
    EXPECT_NE(f.error.find("more than the 4 bytes"), std::string::npos) << f.error;
    const Read u = readPly(
        "ply\nformat ascii 1.0\nelement junk 18446744073709551615\nproperty float a\nend_header\n1 2 3\n");
    EXPECT_FALSE(u.ok);
    const Read o = readPly(
        "ply\nformat ascii 1.0\nelement junk 99999999999999999999999\nproperty float a\nend_header\n1 2 3\n");
    EXPECT_FALSE(o.ok);  // does not even fit 64 bits
    // A list claiming 4e9 entries in a short binary file.
    Bytes b(false);
    for (int i = 0; i < 9; ++i) b.put<float>(0.f);
    b.put<uint32_t>(4000000000u).put<int32_t>(0);
    const Read l = readPly(
        "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uint int vertex_indices\nend_header\n" + b.str());
    EXPECT_FALSE(l.ok);
    EXPECT_NE(l.error.find("ends early in face 0"), std::string::npos) << l.error;
    // A row-less element with a huge count and no properties takes no bytes and no time.
    EXPECT_TRUE(readPly(std::string(kSquareAscii).replace(std::string(kSquareAscii).find("element face"), 0,
                                                         "element nothing 18446744073709551615\n"))
                    .ok);
}

TEST(Ply, IndexOutOfRangeNamesElementAndIndex) {
    std::string s = kSquareAscii;
    s.replace(s.find("3 0 1 4"), 7, "3 0 5 4");
    const Read r = readPly(s);
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("face 1 uses vertex index 5, but the file has 5 vertices"), std::string::npos) << r.error;
    s = kSquareAscii;
    s.replace(s.find("3 0 1 4"), 7, "3 0 -1 4");
    EXPECT_NE(readPly(s).error.find("face 1 uses vertex index -1"), std::string::npos) << readPly(s).error;
    const Read t = readPly(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "element tristrips 2\nproperty list int int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n4 0 1 -2 2\n");
    EXPECT_FALSE(t.ok);
    EXPECT_NE(t.error.find("tristrips 1 uses vertex index -2"), std::string::npos) << t.error;
    // A face element without any vertex element.
    EXPECT_FALSE(readPly("ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n3 0 1 2\n").ok);
    // A face element without an index list, a vertex element without z.
    EXPECT_FALSE(readPly("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n").ok);
    EXPECT_FALSE(readPly("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
                         "element face 1\nproperty list uchar int corners\nend_header\n3 0 1 2\n")
                     .ok);
}

// The PLY files of ../shared/meshes: triangle counts as its manifest states them.
TEST(Ply, RealFiles) {
    if (!fs::exists(kShared / "scan/cow.ply")) GTEST_SKIP() << "no " << kShared;
    struct Case {
        const char* file;
        size_t triangles;
    };
    const Case cases[] = {{"scan/cow.ply", 5804},
                          {"scan/bun_zipper.ply", 69451},
                          {"scan/horse.ply", 96966},
                          {"nonmanifold/dragon_vrip_res3.ply", 47794},
                          {"robustness/Box.ply", 12},
                          {"robustness/test_extra_whitespace.ply", 1},
                          {"robustness/test_more_datatypes.ply", 1}};
    for (const Case& c : cases) {
        const fs::path path = kShared / c.file;
        if (!fs::exists(path)) continue;
        ivm::SourceMesh mesh;
        std::string error;
        ASSERT_TRUE(ivm::importMesh(path.string(), &mesh, &error)) << c.file << ": " << error;
        EXPECT_EQ(mesh.triangleCount(), c.triangles) << c.file;
    }
    ivm::SourceMesh mesh;
    std::string error;
    ASSERT_TRUE(ivm::importMesh((kShared / "scan/cow.ply").string(), &mesh, &error)) << error;
    EXPECT_EQ(mesh.vertexCount(), 2903u);
    ASSERT_TRUE(ivm::importMesh((kShared / "scan/horse.ply").string(), &mesh, &error)) << error;
    EXPECT_EQ(mesh.normals.size(), 3 * mesh.vertexCount());
    ASSERT_TRUE(ivm::importMesh((kShared / "robustness/Box.ply").string(), &mesh, &error)) << error;
    EXPECT_EQ(mesh.vertexCount(), 24u);
    EXPECT_EQ(mesh.polygons, 4u);  // 4 triangles and 4 quads
    EXPECT_FALSE(ivm::importMesh((kShared / "robustness/empty.ply").string(), &mesh, &error));
    EXPECT_FALSE(ivm::importMesh((kShared / "robustness/point_cloud_test_pos.ply").string(), &mesh, &error));
    EXPECT_NE(error.find("no triangles"), std::string::npos) << error;
}

}  // namespace
