// Hand-built .ivm inputs for the tracer and render tests, and a brute-force float64 reference
// intersector over the same files. Independent of the converter: records are computed here, in
// long double, straight from the cluster-local float32 positions the file stores.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "ivm.h"
#include "mesh.h"

namespace ivm::test {

// One triangle in mesh-frame coordinates (world minus the frame translation), float64.
using Triangle = std::array<double, 9>;

struct BuildOptions {
    double translation[3] = {0, 0, 0};  // the frame's translation
    uint32_t cluster_triangles = 64;    // consecutive triangles per cluster
    uint32_t record_format = IVM_RECORD_IVM12;
};

// Clusters consecutive triangles, picks each cluster's origin off its triangles' planes, welds equal
// local positions within a cluster (so a triangle with two equal corners gets a repeated index),
// flags degenerate triangles (zero records) and numbers source triangles in reverse order.
PreparedMesh buildMesh(const std::vector<Triangle>& triangles, const BuildOptions& options);

// Geometry generators (mesh frame). Consecutive triangles are spatially close.
std::vector<Triangle> icosphere(int subdivisions, const double center[3], double radius);
std::vector<Triangle> tessellatedCube(int n, const double center[3], double half_size);
// Inserts `count` degenerate triangles (alternately collinear and with two equal corners), evenly
// spread, built from vertices of their neighbours so that they lie on the surface.
void insertDegenerates(std::vector<Triangle>* triangles, uint32_t every);

// The recorded grazing ray next to an edge of tessellatedCube(12, {0.2, -0.3, 0.4}, 1) with
// insertDegenerates(7), IVM9, that a leaf box once culled (the near face at t 5.4569, the far one at
// 5.706): one copy for the CPU and GPU regression tests.
extern const double kGrazingCubeRayOrigin[3];
extern const double kGrazingCubeRayDir[3];

// A parsed, fully validated file that owns its bytes.
struct LoadedFile {
    std::vector<uint8_t> bytes;
    ivm_file file{};
};
// Serializes and parses; fails the current test (ADD_FAILURE) and returns false on any error.
bool load(const PreparedMesh& mesh, LoadedFile* out);

// Brute force over every non-degenerate triangle of a file, in float64 world coordinates
// (translation + origin + local), Moller-Trumbore without epsilons.
struct RefHit {
    bool hit = false;
    double t = 0, u = 0, v = 0;  // u, v: weights of vertices 1 and 2
    uint32_t triangle = UINT32_MAX;
    double normal[3] = {0, 0, 0};  // unit (v1-v0)x(v2-v0)
};
RefHit referenceIntersect(const ivm_file& file, const double origin[3], const double dir[3], double tnear,
                          double tfar);
// The reference's test against one triangle (for edge checks): barycentrics of the plane hit.
bool referenceTriangle(const ivm_file& file, uint32_t slot, const double origin[3], const double dir[3], double* t,
                       double* u, double* v);
// World position of a vertex.
void worldVertex(const ivm_file& file, uint32_t cluster, uint32_t vertex, double out[3]);

}  // namespace ivm::test
