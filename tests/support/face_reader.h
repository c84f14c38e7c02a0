// What the import tests read back from one of the face readers of import/import.h (readPly, readOff,
// ...): whether it succeeded, its error, the mesh and the faces as the file lists them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "import/import.h"

namespace ivm::test {

struct FaceRead {
    bool ok;
    std::string error;
    SourceMesh mesh;
    FaceList faces;
};

using FaceReader = bool (*)(const std::string&, SourceMesh*, FaceList*, std::string*);

inline FaceRead readFaces(FaceReader reader, const std::string& bytes) {
    FaceRead r;
    r.ok = reader(bytes, &r.mesh, &r.faces, &r.error);
    return r;
}

// The corners of face i, in the file's order.
inline std::vector<uint32_t> face(const FaceList& f, size_t i) {
    return std::vector<uint32_t>(f.corners.begin() + f.offsets[i], f.corners.begin() + f.offsets[i + 1]);
}

}  // namespace ivm::test
