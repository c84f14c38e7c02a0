// The converter's stages, one file each, run in this order by prepareMesh() (tool/convert.cpp):
//
//   clean        classify every source triangle (repeated index, non-finite, zero area)
//   cluster      group triangles into small spatially compact clusters (the topmost nodes of an SAH
//                tree that fit one): file triangle order, TSRC
//   reorigin     choose the frame translation and one origin per cluster (cutting clusters that
//                no single origin serves well)
//   cluster      per-cluster vertex copies, TRIS, VSRC
//   reorigin     store the cluster-local float32 positions and cluster bounds
//   exact_check  prove with exact predicates, on the stored float32 values, that no non-degenerate
//                triangle's plane passes through its cluster's origin; move origins where it does
//   compute_ivm  the inverse vertex matrices, rounded once to float32, and their error bounds
//   build_bvh    the 8-wide two-level BVH (BVHN); triangles reordered into leaf order within each
//                cluster and clusters into the order the top level references them
//
// Each stage is a free function over the representation (SourceMesh in, PreparedMesh being built)
// and the settings. None depends on the number of threads: parallel loops only ever write disjoint
// slots, and reductions are exact (min/max/integer sums) or done in a fixed order.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "convert.h"
#include "mesh.h"

namespace ivm {

// clean.cpp: per source triangle, IVM_TRI_DEGENERATE plus reason bits, or 0.
void cleanTriangles(const SourceMesh& mesh, std::vector<uint8_t>* flags);

// cluster.cpp, step 1: the file triangle order (source_triangles, triangle_flags from
// `source_flags`) and the clusters' triangle ranges (first_triangle, triangle_count). Returns false
// (error set) if the mesh does not fit 32-bit indices.
bool orderTriangles(const SourceMesh& mesh, const std::vector<uint8_t>& source_flags, uint32_t max_triangles,
                    PreparedMesh* out, std::string* error);

// cluster.cpp, step 2, once the ranges are final: each cluster's vertex copies (first_vertex,
// vertex_count, source_vertices), indices, and normals/texcoords when the source has them.
bool buildClusterVertices(const SourceMesh& mesh, PreparedMesh* out, std::string* error);

// cluster.cpp, for tests: the median-split order (orderTriangles step 3) of `count` triangles with
// these centroids (3 floats each; triangle i has source index i), by the path for clusters of at
// most 64 triangles (ranks; used only when count <= 64) or by the general one (key selection and a
// stable partition). Both must give the same order.
std::vector<uint32_t> medianSplitOrderOf(const float* centroids, uint32_t count, bool by_ranks);

// reorigin.cpp: sets out->frame and every cluster origin (local mode: one per cluster near its
// triangles, cutting a cluster in two where one origin cannot serve it well; global mode: one
// translation, origins zero). Works on the triangle ranges; vertices are built afterwards.
void chooseOrigins(const SourceMesh& mesh, const ConvertSettings& settings, PreparedMesh* out);

// reorigin.cpp, for tests: the origin search's pattern search over 8 triangles (corner k, axis j of
// lane l at corners[3k + j][l]) from `o` with first step `step`; returns the best worst kappa and
// leaves its point in `o`. `mask_test`: the AVX-512 path, which tells a winning move by a mask of
// its lanes (only where the CPU has AVX-512F); otherwise the portable one, which forms the maximum.
// Both must take the same moves, bit for bit.
double refineOriginOnPath(const double (&corners)[9][8], double step, double* o, bool mask_test);

// reorigin.cpp, for tests: the indices of the 8 largest of kappa[0 .. count) (count >= 8, every
// kappa >= 0 and not NaN), ties to the smaller index, largest first (among equal ones, the smaller
// index first): the pattern search's active set. `vector`: the AVX-512 path (only where the CPU has
// AVX-512F); otherwise the portable insertion. Both must give the same indices in the same order.
void worstEightOnPath(const double* kappa, size_t count, size_t (&active)[8], bool vector);

// reorigin.cpp: out->positions for cluster c = float32(world - translation - origin), computed in
// double and rounded once; bounds from the stored values. A vertex whose local value is not finite in
// float32 is stored as 0 and the non-degenerate triangles using it become UNREPRESENTABLE.
void storeLocalPositions(const SourceMesh& mesh, uint32_t cluster, PreparedMesh* out);
void storeAllLocalPositions(const SourceMesh& mesh, PreparedMesh* out);

// reorigin.cpp: a new origin for cluster c (local mode) after `attempt` failed proofs: moved off the
// old one by about the cluster's triangle size, in a direction that depends only on `attempt`.
void moveClusterOrigin(const SourceMesh& mesh, uint32_t cluster, uint32_t attempt, PreparedMesh* out);

// reorigin.cpp: a new frame translation (global mode) after `attempt` failed proofs.
void moveGlobalOrigin(const SourceMesh& mesh, uint32_t attempt, PreparedMesh* out);

// exact_check.cpp: the proof. Also flags triangles whose stored float32 corners are exactly collinear
// (ZERO_AREA; counted in stats->zero_area_stored). Returns false (error set) if some cluster still
// has a triangle plane through its origin after the bounded number of moves.
bool exactCheck(const SourceMesh& mesh, const ConvertSettings& settings, PreparedMesh* out, ConvertStats* stats,
                std::string* error);

// exact_check.cpp: the predicate itself, for tests: does the plane of the triangle (a, b, c), given by
// float32 coordinates, pass exactly through (0,0,0)? Exactly collinear corners count as "no plane"
// and give false here; check collinearity separately.
bool planeThroughOrigin(const float* a, const float* b, const float* c);
bool exactlyCollinear(const float* a, const float* b, const float* c);

// exact_check.cpp: the static filters asked before CGAL. true only when the answer is certain from
// double arithmetic and its error bound (the plane of (a, b, c) misses the origin; the corners are
// not collinear); false means "not known", and CGAL decides.
bool certainlyOffOrigin(const float* a, const float* b, const float* c);
bool certainlyNotCollinear(const float* a, const float* b, const float* c);

// compute_ivm.cpp: records, error_bounds and the conditioning statistics; flags UNREPRESENTABLE
// (zero record) and ILL_CONDITIONED.
void computeIvms(PreparedMesh* out, ConvertStats* stats);

// compute_ivm.cpp: one record from three float32 corners, for tests and tools. Returns false when the
// inverse is not representable in float32 (record then all zero). `error_bound` gets the estimate.
bool computeRecord(const float* v0, const float* v1, const float* v2, uint32_t record_format, float* record,
                   float* error_bound);

// build_bvh.cpp: out->bvh, and every per-triangle and per-vertex array permuted into the order it
// implies (format/SPEC.md 6.9). Local coordinates do not change, so records are moved, not recomputed.
void buildStoredBvh(const ConvertSettings& settings, PreparedMesh* out);

}  // namespace ivm
