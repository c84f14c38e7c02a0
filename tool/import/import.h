// Pieces of importMesh() (tool/convert.h) that tests and later importers use on their own: format
// sniffing, the readers written here, and polygon triangulation. importMesh itself is declared in
// convert.h.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "mesh.h"

namespace ivm {

enum class MeshFormat { kUnknown, kEmpty, kObj, kOff, kPly, kStlAscii, kStlBinary, kGltf, kGlb, kDraco };

// The format of a file from its first bytes (`head`, as many as are at hand, ideally >= 4 KiB) and its
// total size; `extension` (lower case, without the dot) only decides between formats the bytes leave
// open, e.g. a text file with no recognisable keyword.
MeshFormat sniffFormat(const uint8_t* head, size_t head_size, uint64_t file_size, const std::string& extension);
const char* formatName(MeshFormat format);

// Faces exactly as a file gives them, before triangulation: face f has the vertex indices
// corners[offsets[f] .. offsets[f+1]).
struct FaceList {
    std::vector<uint32_t> offsets{0};
    std::vector<uint32_t> corners;
    size_t faceCount() const { return offsets.size() - 1; }
};

// Readers of our own, for formats whose OpenMesh 9 readers alter or miss faces (see import.cpp).
// They fill positions (and normals/texcoords where the file has them consistently) of `mesh` and
// the faces; lines and points go to mesh->skipped_*. `bytes` must be NUL-terminated (std::string is).
bool readObj(const std::string& bytes, SourceMesh* mesh, FaceList* faces, std::string* error);
bool readStl(const std::string& bytes, bool binary, SourceMesh* mesh, FaceList* faces, std::string* error);
// PLY (ascii and both binary byte orders): vertex, face and tristrips elements (strips are expanded
// into one 3-corner face per strip triangle). Unlike the two above it keeps every face row, 1- and
// 2-corner ones included (importMesh counts those as skipped), so face f of the file is face f here.
bool readPly(const std::string& bytes, SourceMesh* mesh, FaceList* faces, std::string* error);

// OFF, ascii (every [ST][C][N][4][n]OFF variant): positions as float64, normals and texture
// coordinates where the keyword announces them, faces as written. offIsBinary tells the binary
// variant ("OFF BINARY"), which this reader does not take.
bool readOff(const std::string& bytes, SourceMesh* mesh, FaceList* faces, std::string* error);
bool offIsBinary(const std::string& bytes);

// Triangulates one polygon given by `count` vertex indices into `positions` (3 doubles per vertex),
// appending count-2 triangles (3 indices each) to `out`. Ear clipping in the polygon's best-fit
// (Newell) plane, so concave polygons (and weakly simple ones, with a slit to a hole) come out right;
// a fan only where the polygon is degenerate (no area, mostly repeated vertices, no ear left).
// Returns false when the fan fallback was used.
bool triangulatePolygon(const uint32_t* polygon, size_t count, const double* positions, std::vector<uint32_t>* out);

}  // namespace ivm
