// The inputs every intersection variant of the accuracy study sees: one indexed mesh in float64 world
// coordinates (the truth), and per triangle what each representation stores for it.
//
//   world32        float32(world): what a float32 world-space tracer (Moller-Trumbore, Woop-Benthin-
//                  Wald, Baldwin-Weber, Embree) stores.
//   local / rec9 / rec12
//                  the converter's own output (prepareMesh, local origin mode, the default): frame
//                  translation T, cluster origin C, cluster-local float32 corners, and their IVM9 and
//                  IVM12 records from compute_ivm's computeRecord(). World = T + C + local.
//   rec64          the inverse of the same local corners rounded to float64 instead (IVM in double).
//   grec12         one global origin at world zero, the original method: IVM12 records of world32.
//
// Nothing here intersects anything; triangle_set.cpp only builds these arrays.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace ivm::accuracy {

struct TriangleInputs {
    double world[9];   // truth: corners 0, 1, 2 (x y z each), float64
    float world32[9];  // float32(world)
    // Per-cluster origin (converter, local mode).
    double T[3], C[3];  // frame translation and cluster origin: world = T + C + local
    float local[9];     // stored cluster-local corners
    float rec9[9];      // IVM9 record: rows r0 r1 r2
    float rec12[12];    // IVM12 record: (r_k, q'_k) rows
    double rec64[12];   // IVM in double: (r_k, q'_k) rows of the exact inverse rounded to float64
    float cluster_extent;  // largest |local coordinate| of any vertex of the cluster
    bool local_ok;         // not degenerate in the converted file
    // One global origin at world zero.
    float grec12[12];
    bool global_ok;
};

// An indexed mesh (shared vertices) and every triangle's inputs, in source order.
struct TriangleSet {
    std::vector<double> positions;  // world, 3 per vertex
    std::vector<uint32_t> indices;  // 3 per triangle
    std::vector<TriangleInputs> tris;
    uint32_t clusters = 0;
};

// Runs the converter (prepareMesh, local origins, IVM12 with `cluster_triangles` per cluster) over the
// mesh and fills every representation. Returns false when the converter refuses the mesh.
bool buildTriangleSet(const std::vector<double>& positions, const std::vector<uint32_t>& indices,
                      uint32_t cluster_triangles, TriangleSet* out);

// Generators (world coordinates, indexed, consistently oriented: normals point out of closed ones).
// A closed icosphere: `subdivisions` halvings of the icosahedron's edges.
void icosphere(const double centre[3], double radius, int subdivisions, std::vector<double>* positions,
               std::vector<uint32_t>* indices);
// A terrain: an n x n grid of cells of size `cell` in the plane spanned by u and w through `centre`,
// heights (along u x w) a smooth function of amplitude `cell`, each cell split along a diagonal.
void terrain(const double centre[3], double cell, int n, std::vector<double>* positions,
             std::vector<uint32_t>* indices);

// Every edge shared by exactly two triangles, as (vertex a, vertex b, triangle 1, triangle 2).
struct SharedEdge {
    uint32_t a, b, t0, t1;
};
std::vector<SharedEdge> sharedEdges(const std::vector<uint32_t>& indices);
// For every vertex, the triangles that use it.
std::vector<std::vector<uint32_t>> vertexFans(const std::vector<uint32_t>& indices, size_t vertex_count);

}  // namespace ivm::accuracy
