// The two representations the converter works on: what an importer captured (SourceMesh) and what the
// writer lays out byte for byte (PreparedMesh). Every stage is a free function between them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ivm.h"

namespace ivm {

// Triangles exactly as the source file gave them, in source order: no welding, no topology, nothing
// dropped. Positions are float64 so that node transforms (glTF) are applied without an extra rounding;
// importers of float32 formats store their values exactly.
struct SourceMesh {
    std::string path;
    std::vector<double> positions;  // 3 per vertex, world coordinates
    std::vector<uint32_t> indices;  // 3 per triangle, source triangle order
    std::vector<float> normals;     // empty, or 3 per vertex
    std::vector<float> texcoords;   // empty, or 2 per vertex
    uint64_t skipped_lines = 0;     // line primitives / 2-vertex faces, reported and skipped
    uint64_t skipped_points = 0;    // point primitives / 1-vertex faces, reported and skipped
    // Per triangle: the index of the face (polygon) of the source file it came from. Empty means
    // "triangle i is face i" (importers of pure triangle formats may leave it empty).
    std::vector<uint32_t> source_face;
    uint64_t polygons = 0;      // faces with more than 3 corners, triangulated by the importer
    uint64_t fan_polygons = 0;  // of those, degenerate ones that were fan-triangulated instead of ear-clipped

    size_t vertexCount() const { return positions.size() / 3; }
    size_t triangleCount() const { return indices.size() / 3; }
};

// Exactly the sections of one .ivm file, in file triangle order (cluster by cluster).
struct PreparedMesh {
    ivm_frame frame{};
    std::vector<ivm_cluster> clusters;
    uint32_t record_format = IVM_RECORD_IVM12;
    std::vector<uint32_t> indices;           // TRIS, into `positions`
    std::vector<float> records;              // IVMR, recordFloats() per triangle
    std::vector<float> positions;            // VPOS, cluster-local float32
    std::vector<uint8_t> triangle_flags;     // TFLG
    std::vector<uint32_t> source_triangles;  // TSRC
    std::vector<uint32_t> source_vertices;   // VSRC
    std::vector<float> normals;              // VNRM (optional: empty)
    std::vector<float> texcoords;            // VUV0 (optional: empty)
    std::vector<float> error_bounds;         // TERR (optional: empty)
    std::string metadata_json;               // META (optional: empty)
    std::vector<ivm_bvh_node> bvh;           // BVHN: element 0 the header, then nodes (optional: empty)
    uint32_t bvh_format = IVM_BVH_FORMAT_WIDE8;  // BVHN's format field (IVM_BVH_FORMAT_WIDE8 or _WIDE8_FLAT)

    uint32_t recordFloats() const { return record_format == IVM_RECORD_IVM9 ? 9u : 12u; }
    size_t triangleCount() const { return indices.size() / 3; }
    size_t vertexCount() const { return positions.size() / 3; }
};

}  // namespace ivm
