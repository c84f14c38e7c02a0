// glTF 2.0 (.gltf JSON and .glb binary, through tinygltf) and raw Draco (.drc, through the Draco
// library) readers. The sniffer in import.cpp decides the format from the bytes with looksLike*()
// below and calls importGltf / importDraco; both fill a SourceMesh exactly as mesh.h describes it.
//
// What importGltf reads (details and reasons in gltf.cpp):
//   - every primitive of the default scene (`scene`, else scene 0, else every root node when the
//     file has no scenes), with node transforms (matrix, or T*R*S) composed down the hierarchy in
//     double precision; a mesh used by several nodes gives its triangles once per node (instances
//     are expanded, in traversal order).
//   - TRIANGLES, TRIANGLE_STRIP (glTF's winding alternation) and TRIANGLE_FAN; LINES / LINE_STRIP /
//     LINE_LOOP add their segment count to skipped_lines and POINTS their point count to
//     skipped_points (per instance).
//   - POSITION (float VEC3; integer types only with KHR_mesh_quantization), NORMAL (transformed by
//     the inverse transpose, normalised) and TEXCOORD_0 (float or normalised u8/u16, as stored:
//     KHR_texture_transform is not applied). An attribute that some emitted primitive lacks is
//     dropped for the whole mesh.
//   - sparse accessors, strided and normalised accessors, 8/16/32-bit and absent indices,
//     KHR_draco_mesh_compression, CESIUM_RTC (its centre is added to every world position).
//   - a node whose world transform has a negative determinant (a mirror) has the winding of its
//     triangles swapped (corners 1 and 2), as glTF prescribes, so front faces stay front faces.
//   - triangles come out in traversal order, primitive by primitive, each primitive's in its own
//     order; degenerate triangles are kept. Only the vertices a primitive references are copied
//     (in accessor order), once per instance.
//   - glTF 1.0 (JSON or GLB version 1) is refused with a message, as are files that require
//     EXT_meshopt_compression / KHR_meshopt_compression / EXT_mesh_gpu_instancing.
// Both readers return false with a message in `error` for broken input and never crash on it; a
// file without a single triangle is an error too ("... has no triangles"), with skipped_* filled.
// On failure positions/indices/normals/texcoords are left empty. source_face stays empty
// (triangle i is face i) and polygons / fan_polygons stay 0: glTF and Draco hold triangles only.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "mesh.h"

namespace ivm {

// GLB: the magic "glTF" (any version: importGltf explains why a version other than 2 is refused).
bool looksLikeGlb(const std::vector<uint8_t>& bytes);
// glTF JSON: after an optional UTF-8 byte order mark and whitespace the text starts with '{' and
// somewhere holds the key "asset".
bool looksLikeGltf(const std::vector<uint8_t>& bytes);
// Draco: the magic "DRACO".
bool looksLikeDraco(const std::vector<uint8_t>& bytes);
// The same on bytes held elsewhere (importMesh keeps the file in a std::string).
bool looksLikeGlb(const uint8_t* data, size_t size);
bool looksLikeGltf(const uint8_t* data, size_t size);
bool looksLikeDraco(const uint8_t* data, size_t size);

// `bytes` is the whole file; `path` names it (external buffers are resolved relative to its
// directory, and it goes into messages). GLB or JSON is decided from the bytes, not the name.
bool importGltf(const std::string& path, const std::vector<uint8_t>& bytes, SourceMesh* mesh, std::string* error);

// A raw Draco file. A Draco point cloud (no faces) is an error, "Draco point cloud has no
// triangles (N points)", with mesh->skipped_points = N.
bool importDraco(const std::string& path, const std::vector<uint8_t>& bytes, SourceMesh* mesh, std::string* error);

// The same without a copy into a vector: `data` holds the whole file, `size` bytes.
bool importGltf(const std::string& path, const uint8_t* data, size_t size, SourceMesh* mesh, std::string* error);
bool importDraco(const std::string& path, const uint8_t* data, size_t size, SourceMesh* mesh, std::string* error);

}  // namespace ivm
