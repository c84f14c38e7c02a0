// The converter as one pure function of its input and settings: importMesh() reads any supported file
// into a SourceMesh; prepareMesh() runs the stages (clean, cluster, re-origin, exact check, compute
// IVMs) and fills the PreparedMesh that serializeIvm() writes. Nothing here touches the file system
// except importMesh reading its input.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "mesh.h"

namespace ivm {

enum class OriginMode { kLocal, kGlobal };

// Zero/default values are the defaults the command line documents.
struct ConvertSettings {
    OriginMode origin = OriginMode::kLocal;
    uint32_t record_format = IVM_RECORD_IVM12;  // IVM_RECORD_IVM9 or IVM_RECORD_IVM12
    uint32_t cluster_triangles = 64;            // most triangles per cluster
    std::string source_name;                    // recorded in META (file name only, no directories)
    bool error_bounds = true;                   // write TERR (per-triangle error bound estimates)
    bool bvh = true;                            // write BVHN (and order triangles and clusters for it)
    // Its format: IVM_BVH_FORMAT_WIDE8 (two levels, SPEC 6.9) or IVM_BVH_FORMAT_WIDE8_FLAT (one level,
    // 6.9.1; a mesh of more clusters than a format 2 leaf can name gets format 1).
    uint32_t bvh_format = IVM_BVH_FORMAT_WIDE8_FLAT;
};

// What prepareMesh found and did; also what --report writes for a file.
struct ConvertStats {
    uint64_t source_triangles = 0, source_vertices = 0;
    uint64_t zero_area = 0, repeated_index = 0, non_finite = 0, unrepresentable = 0;
    uint64_t skipped_lines = 0, skipped_points = 0;
    uint64_t clusters = 0, origin_retries = 0;
    uint64_t ill_conditioned = 0;                 // error bound estimate > 1e-5
    double error_bound_max = 0, error_bound_p99 = 0;
    std::vector<std::pair<uint32_t, double>> worst_triangles;  // (source triangle, bound), worst first
    uint64_t zero_area_stored = 0;   // of zero_area: flat only after rounding to the stored float32 values
    uint64_t degenerate = 0;         // triangles flagged IVM_TRI_DEGENERATE, for any reason
    uint64_t polygons = 0, fan_polygons = 0;  // source faces > 3 corners; of those, fan-triangulated
    uint64_t vertices = 0;           // stored (per-cluster copies)
    // Seconds by phase, in pipeline order.
    double read_s = 0, clean_s = 0, cluster_s = 0, reorigin_s = 0, exact_check_s = 0, ivm_s = 0, bvh_s = 0, write_s = 0;
};

// Reads a mesh file; the format is found from the bytes (extension only as a tie-break).
bool importMesh(const std::string& path, SourceMesh* mesh, std::string* error);

// Runs the stages. Returns false with `error` set when no valid file can be made (the exact check
// fails after every retry, or the mesh is too large for 32-bit indices).
bool prepareMesh(const SourceMesh& mesh, const ConvertSettings& settings, PreparedMesh* out, ConvertStats* stats,
                 std::string* error);

}  // namespace ivm
