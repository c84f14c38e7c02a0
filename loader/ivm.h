/*
 * ivm.h - the .ivm file format: its byte layout, declared once, and a single-header reader.
 *
 * This header is the one place where the bytes of an .ivm file are declared. The converter's writer,
 * this loader, the CPU tracer and the GLSL compute kernels all include it; format/SPEC.md is the
 * normative prose for the same layout and refers back here. Format version 1.1.
 *
 * USING IT
 *   In exactly one C or C++ translation unit:
 *       #define IVM_LOADER_IMPLEMENTATION
 *       #include "ivm.h"
 *   Everywhere else include it plainly. It needs only the C standard library headers, compiles as
 *   strict C99 and as C++17, keeps no global state and never allocates.
 *
 *   From GLSL, define IVM_GLSL before including it: only the layout constants (plain #defines) are
 *   seen, so the kernels index the mapped sections with the same numbers as the C code.
 *
 * OWNERSHIP
 *   ivm_parse() borrows the caller's bytes (a buffer or a read-only memory map). Every pointer in the
 *   resulting ivm_file points into those bytes and is valid for as long as they are; nothing is copied.
 *   The buffer must be 8-byte aligned (malloc, new and mmap all are); 64-byte alignment gives aligned
 *   SIMD and GPU access to every section, because payloads sit at multiples of 64 in the file.
 *
 * TWO LEVELS OF CHECKING
 *   ivm_parse()    always checks the whole structure: identifier, version, header and table checksums,
 *                  table bounds, alignment, overlaps, required sections, size = count x stride, and the
 *                  agreement of counts between sections. O(number of sections); touches no payload.
 *   ivm_validate() opt-in O(n) checks of the data: payload checksums, zero padding, indices in range,
 *                  finite values, cluster ranges and bounds, triangle flags against their records.
 *   A file that passes both can be traced without further checks: no index leaves its array.
 *
 * Every fallible call returns an ivm_result. ivm_result_name() gives its stable code
 * ("IVM_ERROR_TRUNCATED"), ivm_result_string() a sentence, ivm_result_rule() the number of the rule
 * in format/SPEC.md that it enforces.
 */
#ifndef IVM_H
#define IVM_H

/* ============================================================================================= */
/* Layout constants. Plain #defines with unsigned literals only: this block is also valid GLSL.  */
/* ============================================================================================= */

#define IVM_FORMAT_VERSION_MAJOR 1u
#define IVM_FORMAT_VERSION_MINOR 1u

#define IVM_HEADER_SIZE 64u        /* bytes; the section table follows at this offset */
#define IVM_SECTION_ENTRY_SIZE 48u /* bytes per section table entry */
#define IVM_PAYLOAD_ALIGNMENT 64u  /* every non-empty payload starts at a multiple of this */
#define IVM_MAX_SECTIONS 256u

/* Section type codes: four ASCII characters read as a little-endian uint32. */
#define IVM_SECTION_TRIS 0x53495254u /* "TRIS" triangle vertex indices, 3 x uint32             */
#define IVM_SECTION_IVMR 0x524D5649u /* "IVMR" inverse vertex matrices, slot i = triangle i      */
#define IVM_SECTION_VPOS 0x534F5056u /* "VPOS" vertex positions, 3 x float32, cluster-local      */
#define IVM_SECTION_CLUS 0x53554C43u /* "CLUS" cluster table: triangle ranges and their origins  */
#define IVM_SECTION_ORIG 0x4749524Fu /* "ORIG" the mesh frame: float64 world translation         */
#define IVM_SECTION_TFLG 0x474C4654u /* "TFLG" per-triangle flags, uint8                        */
#define IVM_SECTION_TSRC 0x43525354u /* "TSRC" each triangle's index in the source mesh, uint32  */
#define IVM_SECTION_VSRC 0x43525356u /* "VSRC" each vertex's index in the source mesh, uint32    */
#define IVM_SECTION_VNRM 0x4D524E56u /* "VNRM" vertex normals, 3 x float32 (optional)           */
#define IVM_SECTION_VUV0 0x30565556u /* "VUV0" texture coordinates, 2 x float32 (optional)      */
#define IVM_SECTION_TERR 0x52524554u /* "TERR" per-triangle error bound estimate, float32        */
#define IVM_SECTION_BVHN 0x4E485642u /* "BVHN" acceleration structure: 8-wide two-level BVH (1.1) */
#define IVM_SECTION_META 0x4154454Du /* "META" UTF-8 JSON metadata (optional)                    */

/* Section entry flags. */
#define IVM_SECTION_FLAG_REQUIRED 1u /* a reader that does not know the type must refuse the file */

/* IVMR record variants (the section's format field) and their strides in bytes. */
#define IVM_RECORD_IVM9 1u          /* rows r0 r1 r2 of M^-1: 9 float32                       */
#define IVM_RECORD_IVM12 2u         /* rows (r_k, q'_k) of [M^-1 | q']: 3 x 4 float32          */
#define IVM_RECORD_IVM9_STRIDE 36u
#define IVM_RECORD_IVM12_STRIDE 48u
#define IVM_RECORD_IVM9_FLOATS 9u
#define IVM_RECORD_IVM12_FLOATS 12u

/* Fixed strides of the other sections. */
#define IVM_TRIS_STRIDE 12u
#define IVM_VPOS_STRIDE 12u
#define IVM_CLUS_STRIDE 64u
#define IVM_ORIG_STRIDE 32u
#define IVM_TFLG_STRIDE 1u
#define IVM_TSRC_STRIDE 4u
#define IVM_VSRC_STRIDE 4u
#define IVM_VNRM_STRIDE 12u
#define IVM_VUV0_STRIDE 8u
#define IVM_TERR_STRIDE 4u
#define IVM_META_STRIDE 1u

/* Cluster record: byte offsets of its fields (see ivm_cluster). */
#define IVM_CLUS_ORIGIN_OFFSET 0u          /* 3 x float64 */
#define IVM_CLUS_FIRST_TRIANGLE_OFFSET 24u /* uint32 */
#define IVM_CLUS_TRIANGLE_COUNT_OFFSET 28u /* uint32 */
#define IVM_CLUS_FIRST_VERTEX_OFFSET 32u   /* uint32 */
#define IVM_CLUS_VERTEX_COUNT_OFFSET 36u   /* uint32 */
#define IVM_CLUS_BOUNDS_MIN_OFFSET 40u     /* 3 x float32 */
#define IVM_CLUS_BOUNDS_MAX_OFFSET 52u     /* 3 x float32 */

/* BVHN: the acceleration structure (format/SPEC.md section 6.9). Element 0 of the section is the
 * header (ivm_bvh_header); elements 1 .. count-1 are 8-wide nodes (ivm_bvh_node). A node index is an
 * element index, so 0 is never a node and the top-level root is element 1. Top-level nodes come first
 * (1 .. top_node_count), then one bottom-level tree per cluster reference, each in breadth-first order.
 * Child slot i of a node: box = (bounds_lo[k][i], bounds_hi[k][i]) for axis k; link = child[i];
 * kind from meta[i]:
 *   child == IVM_BVH_EMPTY                  empty slot (meta 0, box all zero bits); empty slots
 *                                           come after every used slot
 *   meta == IVM_BVH_META_INNER (0)          inner: child is a node of the same level
 *   meta &  IVM_BVH_META_CLUSTER (top only) cluster reference: cluster = meta & IVM_BVH_META_INDEX_MASK,
 *                                           child = root node of that cluster's bottom-level tree
 *   1 <= meta <= IVM_BVH_MAX_LEAF_TRIANGLES (bottom only) leaf: meta triangles, file slots
 *                                           child .. child + meta - 1, contiguous IVMR records
 * Top-level boxes are float32 in the mesh frame (world - ORIG translation); bottom-level boxes are
 * float32 in their cluster's local frame (the frame of VPOS). */
#define IVM_BVH_FORMAT_WIDE8 1u           /* the section's format field */
#define IVM_BVH_STRIDE 256u                /* bytes per element: header and nodes alike */
#define IVM_BVH_WIDTH 8u                   /* child slots per node */
#define IVM_BVH_EMPTY 0xFFFFFFFFu          /* child link of an empty slot */
#define IVM_BVH_META_INNER 0u              /* meta of an inner child (and of an empty slot) */
#define IVM_BVH_META_CLUSTER 0x80000000u   /* meta bit of a cluster reference (top level) */
#define IVM_BVH_META_INDEX_MASK 0x7FFFFFFFu
#define IVM_BVH_MAX_LEAF_TRIANGLES 16u     /* largest leaf the format allows */
#define IVM_BVH_MAX_DEPTH 64u              /* most levels of the top tree, and of each bottom tree */

/* BVHN format 2 (1.2, format/SPEC.md 6.9.1): one tree in the mesh frame, same header and nodes.
 * top_node_count = count - 1, cluster_refs = bottom_depth = 0; slot kinds:
 *   child == IVM_BVH_EMPTY                  empty slot, as format 1
 *   meta == IVM_BVH_META_INNER (0)          inner: child is a node (breadth-first, as format 1's top)
 *   meta &  IVM_BVH_META_LEAF               leaf: n = (meta & IVM_BVH_LEAF_COUNT_MASK) + 1 triangles,
 *                                           file slots child .. child + n - 1, all of cluster
 *                                           c = (meta & ~IVM_BVH_META_LEAF) >> IVM_BVH_LEAF_CLUSTER_SHIFT
 * Every box is float32 in the mesh frame (a leaf's holds origin_c + VPOS of its vertices, float64).
 * A depth-first walk taking used slots in slot order meets the leaves in ascending triangle order. */
#define IVM_BVH_FORMAT_WIDE8_FLAT 2u       /* the section's format field */
#define IVM_BVH_META_LEAF 0x80000000u      /* meta bit of a format 2 leaf */
#define IVM_BVH_LEAF_CLUSTER_SHIFT 4u      /* format 2 leaf: cluster index above the count */
#define IVM_BVH_LEAF_COUNT_MASK 0xFu       /* format 2 leaf: triangle count minus 1 */
#define IVM_BVH_LEAF_MAX_CLUSTERS 0x08000000u /* format 2: cluster indices below 2^27 */

/* ivm_bvh_node field offsets in bytes; each array has IVM_BVH_WIDTH entries, one per slot. */
#define IVM_BVH_NODE_LO_X_OFFSET 0u        /* float32[8] */
#define IVM_BVH_NODE_LO_Y_OFFSET 32u       /* float32[8] */
#define IVM_BVH_NODE_LO_Z_OFFSET 64u       /* float32[8] */
#define IVM_BVH_NODE_HI_X_OFFSET 96u       /* float32[8] */
#define IVM_BVH_NODE_HI_Y_OFFSET 128u      /* float32[8] */
#define IVM_BVH_NODE_HI_Z_OFFSET 160u      /* float32[8] */
#define IVM_BVH_NODE_CHILD_OFFSET 192u     /* uint32[8] */
#define IVM_BVH_NODE_META_OFFSET 224u      /* uint32[8] */

/* ivm_bvh_header field offsets in bytes (element 0 of BVHN). */
#define IVM_BVH_HEADER_WIDTH_OFFSET 0u              /* uint32: IVM_BVH_WIDTH */
#define IVM_BVH_HEADER_TOP_NODE_COUNT_OFFSET 4u     /* uint32: top-level nodes, elements 1 .. n */
#define IVM_BVH_HEADER_CLUSTER_REFS_OFFSET 8u       /* uint32: cluster references = bottom trees */
#define IVM_BVH_HEADER_MAX_LEAF_OFFSET 12u          /* uint32: largest leaf, in triangles */
#define IVM_BVH_HEADER_TOP_DEPTH_OFFSET 16u         /* uint32: levels of the top tree */
#define IVM_BVH_HEADER_BOTTOM_DEPTH_OFFSET 20u      /* uint32: levels of the deepest bottom tree */
#define IVM_BVH_HEADER_BOUNDS_LO_OFFSET 32u         /* float32[3]: mesh frame box of everything */
#define IVM_BVH_HEADER_BOUNDS_HI_OFFSET 44u         /* float32[3] */

/* Origin modes (ivm_frame.origin_mode). */
#define IVM_ORIGIN_LOCAL 0u  /* each cluster has an origin of its own (the default) */
#define IVM_ORIGIN_GLOBAL 1u /* one origin for the whole mesh: every cluster origin is zero */

/* Per-triangle flags (TFLG). DEGENERATE is set exactly when one of the reason bits is. */
#define IVM_TRI_DEGENERATE 0x01u       /* never hit; its IVM record is all zero bits          */
#define IVM_TRI_ZERO_AREA 0x02u        /* distinct indices, collinear or coincident positions */
#define IVM_TRI_REPEATED_INDEX 0x04u   /* two of its three indices are equal                  */
#define IVM_TRI_NON_FINITE 0x08u       /* a source coordinate was NaN or infinite             */
#define IVM_TRI_UNREPRESENTABLE 0x10u  /* its inverse overflows or underflows float32          */
#define IVM_TRI_ILL_CONDITIONED 0x20u  /* informative: error bound estimate above 1e-5         */
#define IVM_TRI_REASON_MASK 0x1Eu
#define IVM_TRI_KNOWN_MASK 0x3Fu

#ifndef IVM_GLSL /* ======================= everything below is C and C++ only ================ */

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The 8 identifier bytes. Each catches a transport fault, as PNG's do: the high bit a 7-bit channel,
 * CR LF a newline conversion, ^Z a DOS "type", the final LF an LF -> CR LF conversion. */
#define IVM_IDENTIFIER_BYTES {0x89u, 0x49u, 0x56u, 0x4Du, 0x0Du, 0x0Au, 0x1Au, 0x0Au} /* \x89 I V M \r \n ^Z \n */

/* Header, 64 bytes at offset 0. All fields little-endian. */
typedef struct ivm_header {
    uint8_t identifier[8];     /*  0: IVM_IDENTIFIER_BYTES                                    */
    uint16_t version_major;    /*  8: 1; a reader refuses any other major version             */
    uint16_t version_minor;    /* 10: 0; newer minors only add optional or flagged sections   */
    uint32_t header_size;      /* 12: 64                                                      */
    uint64_t file_size;        /* 16: the whole file, in bytes                                */
    uint64_t section_table_offset; /* 24: 64                                                  */
    uint32_t section_count;    /* 32: entries in the table, at most IVM_MAX_SECTIONS          */
    uint32_t section_entry_size; /* 36: 48                                                    */
    uint32_t flags;            /* 40: 0 in version 1.0                                        */
    uint32_t table_checksum;   /* 44: CRC-32C of the section table's bytes                    */
    uint32_t reserved[3];      /* 48: 0                                                       */
    uint32_t header_checksum;  /* 60: CRC-32C of bytes 0..59                                  */
} ivm_header;                  /* total: 64 bytes */

/* Section table entry, 48 bytes. */
typedef struct ivm_section_entry {
    uint32_t type;     /*  0: IVM_SECTION_*                                                   */
    uint32_t flags;    /*  4: IVM_SECTION_FLAG_*                                              */
    uint64_t offset;   /*  8: payload offset, a multiple of 64; 0 when size is 0              */
    uint64_t size;     /* 16: payload bytes, = count * stride                                 */
    uint64_t count;    /* 24: elements                                                        */
    uint32_t stride;   /* 32: bytes per element                                               */
    uint32_t format;   /* 36: element variant (IVMR: IVM_RECORD_*); 0 where there is only one */
    uint32_t checksum; /* 40: CRC-32C of the payload                                          */
    uint32_t reserved; /* 44: 0                                                               */
} ivm_section_entry;   /* total: 48 bytes */

/* CLUS element, 64 bytes: a contiguous range of triangles and of vertices with their own origin.
 * World position of a vertex v of this cluster = frame.translation + origin + VPOS[v], in float64. */
typedef struct ivm_cluster {
    double origin[3];        /*  0: relative to the frame's translation                        */
    uint32_t first_triangle; /* 24 */
    uint32_t triangle_count; /* 28 */
    uint32_t first_vertex;   /* 32 */
    uint32_t vertex_count;   /* 36 */
    float bounds_min[3];     /* 40: box of the cluster's vertices, in its local frame          */
    float bounds_max[3];     /* 52 */
} ivm_cluster;               /* total: 64 bytes */

/* ORIG element, 32 bytes. */
typedef struct ivm_frame {
    double translation[3]; /*  0: world = translation + cluster origin + local               */
    uint32_t origin_mode;  /* 24: IVM_ORIGIN_*                                               */
    uint32_t reserved;     /* 28: 0                                                          */
} ivm_frame;               /* total: 32 bytes */

/* IVMR elements. M = [v0 v1 v2] has the triangle's local vertex positions as columns; the record
 * holds the rows r_k of M^-1, so the barycentric weights of a point p are b_k = r_k . p, and the
 * plane of the triangle is q' . p = 1 with q' = r0 + r1 + r2. Degenerate triangles: all zero. */
typedef struct ivm_record9 {
    float r[3][3]; /* r[k] = row k of M^-1 */
} ivm_record9;     /* total: 36 bytes */

typedef struct ivm_record12 {
    float r[3][4]; /* r[k] = (row k of M^-1, q'_k): q' rounded once from the exact inverse */
} ivm_record12;    /* total: 48 bytes */

/* BVHN element 0, 256 bytes. */
typedef struct ivm_bvh_header {
    uint32_t width;              /*  0: IVM_BVH_WIDTH                                            */
    uint32_t top_node_count;     /*  4: top-level nodes are elements 1 .. top_node_count; 0: empty  */
    uint32_t cluster_refs;       /*  8: cluster references in the top level = bottom-level trees */
    uint32_t max_leaf_triangles; /* 12: largest leaf (1 .. IVM_BVH_MAX_LEAF_TRIANGLES), 0 if empty */
    uint32_t top_depth;          /* 16: levels of the top tree (1 for a lone root), 0 if empty   */
    uint32_t bottom_depth;       /* 20: levels of the deepest bottom tree                        */
    uint32_t reserved0[2];       /* 24: 0                                                         */
    float bounds_lo[3];          /* 32: mesh-frame box holding every top-level root slot box     */
    float bounds_hi[3];          /* 44                                                            */
    uint32_t reserved1[50];      /* 56: 0                                                         */
} ivm_bvh_header;                /* total: 256 bytes */

/* BVHN elements 1 .. count-1: one 8-wide node, child boxes stored structure-of-arrays so that one
 * 32-byte load gives one plane of all eight boxes. */
typedef struct ivm_bvh_node {
    float bounds_lo[3][8];  /*   0: bounds_lo[axis][slot]                                         */
    float bounds_hi[3][8];  /*  96: bounds_hi[axis][slot]                                         */
    uint32_t child[8];      /* 192: node index, first triangle, or IVM_BVH_EMPTY                  */
    uint32_t meta[8];       /* 224: 0 inner/empty, IVM_BVH_META_CLUSTER | cluster, or leaf count  */
} ivm_bvh_node;             /* total: 256 bytes */

/* Results. One list; the enum, the names, the sentences and the rule numbers all come from it.
 * X(name, rule in format/SPEC.md (0: not a file error), sentence) */
#define IVM_RESULT_LIST(X)                                                                            \
    X(IVM_OK, 0, "no error")                                                                          \
    X(IVM_ERROR_INVALID_ARGUMENT, 0, "a required argument is null")                                 \
    X(IVM_ERROR_MISALIGNED_BUFFER, 0, "the buffer is not 8-byte aligned")                            \
    X(IVM_ERROR_UNSUPPORTED_PLATFORM, 0, "this reader runs on little-endian hosts only")             \
    X(IVM_ERROR_BAD_IDENTIFIER, 1, "the file does not start with the .ivm identifier")              \
    X(IVM_ERROR_TRUNCATED, 2, "the file is shorter than its header says (truncated)")               \
    X(IVM_ERROR_UNSUPPORTED_VERSION, 3, "the format's major version is not 1")                      \
    X(IVM_ERROR_HEADER_CHECKSUM, 4, "the header checksum does not match")                           \
    X(IVM_ERROR_BAD_HEADER, 5, "a header field has a value version 1 does not allow")               \
    X(IVM_ERROR_TRAILING_BYTES, 6, "the file is longer than its header says")                       \
    X(IVM_ERROR_TABLE_CHECKSUM, 7, "the section table checksum does not match")                     \
    X(IVM_ERROR_BAD_SECTION_ENTRY, 8, "a section entry has reserved bits or fields set")            \
    X(IVM_ERROR_SECTION_SIZE, 9, "a section's size is not its count times its stride")              \
    X(IVM_ERROR_SECTION_BOUNDS, 10, "a section lies outside the file or over the section table")    \
    X(IVM_ERROR_SECTION_ALIGNMENT, 11, "a section's offset is not a multiple of 64")                \
    X(IVM_ERROR_SECTION_OVERLAP, 12, "sections overlap or are not in offset order")                 \
    X(IVM_ERROR_DUPLICATE_SECTION, 13, "a section type appears more than once")                     \
    X(IVM_ERROR_UNKNOWN_REQUIRED_SECTION, 14, "an unknown section is flagged as required")          \
    X(IVM_ERROR_SECTION_LAYOUT, 15, "a known section has the wrong stride or format")               \
    X(IVM_ERROR_MISSING_SECTION, 16, "a required section is missing")                               \
    X(IVM_ERROR_COUNT_MISMATCH, 17, "element counts of related sections disagree")                  \
    X(IVM_ERROR_SECTION_CHECKSUM, 18, "a section's payload checksum does not match")                \
    X(IVM_ERROR_PADDING_NOT_ZERO, 19, "bytes between sections are not zero")                        \
    X(IVM_ERROR_BAD_FRAME, 20, "the mesh frame is not finite or has an unknown origin mode")        \
    X(IVM_ERROR_CLUSTER_RANGE, 21, "clusters do not cover the triangles and vertices in order")     \
    X(IVM_ERROR_INDEX_OUT_OF_RANGE, 22, "a triangle uses a vertex outside its cluster's range")     \
    X(IVM_ERROR_NON_FINITE, 23, "a position, record or bound is NaN or infinite")                   \
    X(IVM_ERROR_CLUSTER_BOUNDS, 24, "a vertex lies outside its cluster's bounds")                   \
    X(IVM_ERROR_BAD_TRIANGLE_FLAGS, 25, "triangle flags are unknown or disagree with each other")   \
    X(IVM_ERROR_DEGENERATE_RECORD, 26, "a degenerate triangle's record is not all zero")             \
    X(IVM_ERROR_BVH_STRUCTURE, 27, "the acceleration structure's header or node links are malformed") \
    X(IVM_ERROR_BVH_LEAVES, 28, "the acceleration structure's leaves do not tile the triangles")    \
    X(IVM_ERROR_BVH_BOUNDS, 29, "an acceleration structure box is not finite or misses its content")

typedef enum ivm_result {
#define IVM_X_ENUM(name, rule, text) name,
    IVM_RESULT_LIST(IVM_X_ENUM)
#undef IVM_X_ENUM
    IVM_RESULT_COUNT
} ivm_result;

/* Where a problem was found. Fields that do not apply are IVM_NO_LOCATION / 0. */
#define IVM_NO_LOCATION UINT64_MAX
typedef struct ivm_diagnostic {
    ivm_result result;
    uint32_t section_type; /* the section concerned, or 0 */
    uint64_t byte_offset;  /* offset in the file of the offending bytes, or IVM_NO_LOCATION */
    uint64_t element;      /* element index within the section, or IVM_NO_LOCATION */
} ivm_diagnostic;

/* A section as found in the table, with a pointer to its payload (NULL when empty). */
typedef struct ivm_section {
    uint32_t type, flags;
    uint64_t offset, size, count;
    uint32_t stride, format, checksum;
    const void* data;
} ivm_section;

/* A parsed file: views into the caller's bytes. Optional sections that are absent are NULL. */
typedef struct ivm_file {
    const uint8_t* bytes;
    uint64_t size;
    uint16_t version_major, version_minor;
    uint32_t section_count;

    uint32_t triangle_count;
    uint32_t vertex_count;
    uint32_t cluster_count;
    uint32_t record_format;  /* IVM_RECORD_IVM9 or IVM_RECORD_IVM12 */
    uint32_t record_floats;  /* 9 or 12: floats per IVMR record */

    const uint32_t* indices;          /* TRIS: 3 per triangle                   */
    const float* records;             /* IVMR: record_floats per triangle       */
    const float* positions;           /* VPOS: 3 per vertex, cluster-local      */
    const ivm_cluster* clusters;      /* CLUS                                   */
    const ivm_frame* frame;           /* ORIG                                   */
    const uint8_t* triangle_flags;    /* TFLG                                   */
    const uint32_t* source_triangles; /* TSRC                                   */
    const uint32_t* source_vertices;  /* VSRC, optional                         */
    const float* normals;             /* VNRM, optional                         */
    const float* texcoords;           /* VUV0, optional                         */
    const float* error_bounds;        /* TERR, optional                         */
    const uint8_t* bvh_nodes;         /* BVHN payload, optional (any format)    */
    uint64_t bvh_nodes_size;
    /* BVHN of format IVM_BVH_FORMAT_WIDE8 or IVM_BVH_FORMAT_WIDE8_FLAT, which bvh_format says (NULL and
     * 0 otherwise: another format is ignored). A reader that knows one format only MUST test
     * bvh_format, not just bvh. bvh_elements points at element 0, so bvh_elements[i] is node i for
     * 1 <= i < bvh_element_count. */
    const ivm_bvh_header* bvh;
    const ivm_bvh_node* bvh_elements;
    uint32_t bvh_element_count;
    uint32_t bvh_format;              /* IVM_BVH_FORMAT_WIDE8 (1), IVM_BVH_FORMAT_WIDE8_FLAT (2), or 0 */
    const char* metadata;             /* META, optional, not NUL-terminated     */
    uint64_t metadata_size;
} ivm_file;

/* Checks for ivm_validate(); IVM_CHECK_ALL is every one. */
enum {
    IVM_CHECK_CHECKSUMS = 1u << 0, /* payload CRC-32C of every section, known or not */
    IVM_CHECK_PADDING = 1u << 1,   /* bytes between and after sections are zero */
    IVM_CHECK_FRAME = 1u << 2,     /* ORIG finite, known mode */
    IVM_CHECK_CLUSTERS = 1u << 3,  /* ranges, indices in range, bounds */
    IVM_CHECK_VALUES = 1u << 4,    /* finite positions, records, normals, bounds */
    IVM_CHECK_FLAGS = 1u << 5,     /* flags known and consistent; degenerate records zero */
    IVM_CHECK_BVH = 1u << 6,       /* BVHN links, leaves and boxes (when the file has one) */
    IVM_CHECK_ALL = 0x7Fu
};

/* Parses the structure of size bytes at data into *file. Reads the header and the section table only;
 * allocates nothing. On failure *file is zeroed and, when diag is not NULL, *diag says where. */
ivm_result ivm_parse(const void* data, size_t size, ivm_file* file, ivm_diagnostic* diag);

/* Runs the data checks selected by `checks` (IVM_CHECK_*) over a parsed file and stops at the first
 * failure; the order in which rules are reached is stated in format/SPEC.md section 11. O(file size);
 * allocates nothing. */
ivm_result ivm_validate(const ivm_file* file, uint32_t checks, ivm_diagnostic* diag);

/* A way for ivm_validate_parallel to share its work between threads: run(context, count, task, arg)
 * must call task(arg, i) exactly once for every i in [0, count), on any threads and in any order, and
 * return when every call has returned. The loader itself starts no thread. */
typedef void (*ivm_task)(void* arg, uint32_t index);
typedef void (*ivm_run_tasks)(void* context, uint32_t count, ivm_task task, void* arg);

/* ivm_validate with its longest serial check (the BVHN of format 2) split into tasks given to `run`
 * (NULL: ivm_validate itself). The same result and diagnostic as ivm_validate for every file. */
ivm_result ivm_validate_parallel(const ivm_file* file, uint32_t checks, ivm_diagnostic* diag, ivm_run_tasks run,
                                 void* context);

/* The index-th entry of the section table (0 <= index < file->section_count). */
ivm_result ivm_section_at(const ivm_file* file, uint32_t index, ivm_section* section);

/* Finds the section of the given type; returns 1 and fills *section when present, else 0. */
int ivm_find_section(const ivm_file* file, uint32_t type, ivm_section* section);

/* Names, sentences and spec rule numbers of results; "IVM_UNKNOWN_RESULT" / 0 out of range. */
const char* ivm_result_name(ivm_result result);
const char* ivm_result_string(ivm_result result);
uint32_t ivm_result_rule(ivm_result result);

/* The four type characters of a section code into out[5] ("TRIS"); non-printable bytes become '?'. */
void ivm_section_type_name(uint32_t type, char out[5]);

/* CRC-32C (Castagnoli, reflected polynomial 0x82F63B78, initial value and final xor 0xFFFFFFFF) of
 * size bytes, continuing from a previous result `crc` (pass 0 to start). */
uint32_t ivm_crc32c(uint32_t crc, const void* data, size_t size);

#ifdef __cplusplus
} /* extern "C" */
#endif

/* Compile-time checks of the layout: the structs above must have exactly the sizes and offsets
 * that the #defines (and so the GLSL code and format/SPEC.md) state. */
#if defined(__cplusplus)
#define IVM_STATIC_ASSERT(cond, msg) static_assert(cond, #msg)
#else
#define IVM_STATIC_ASSERT(cond, msg) typedef char ivm_static_assert_##msg[(cond) ? 1 : -1]
#endif
IVM_STATIC_ASSERT(sizeof(ivm_header) == IVM_HEADER_SIZE, header_size);
IVM_STATIC_ASSERT(offsetof(ivm_header, file_size) == 16, header_file_size);
IVM_STATIC_ASSERT(offsetof(ivm_header, table_checksum) == 44, header_table_checksum);
IVM_STATIC_ASSERT(offsetof(ivm_header, header_checksum) == 60, header_checksum);
IVM_STATIC_ASSERT(sizeof(ivm_section_entry) == IVM_SECTION_ENTRY_SIZE, entry_size);
IVM_STATIC_ASSERT(offsetof(ivm_section_entry, checksum) == 40, entry_checksum);
IVM_STATIC_ASSERT(sizeof(ivm_cluster) == IVM_CLUS_STRIDE, cluster_size);
IVM_STATIC_ASSERT(offsetof(ivm_cluster, first_triangle) == IVM_CLUS_FIRST_TRIANGLE_OFFSET, cluster_first_triangle);
IVM_STATIC_ASSERT(offsetof(ivm_cluster, vertex_count) == IVM_CLUS_VERTEX_COUNT_OFFSET, cluster_vertex_count);
IVM_STATIC_ASSERT(offsetof(ivm_cluster, bounds_min) == IVM_CLUS_BOUNDS_MIN_OFFSET, cluster_bounds_min);
IVM_STATIC_ASSERT(offsetof(ivm_cluster, bounds_max) == IVM_CLUS_BOUNDS_MAX_OFFSET, cluster_bounds_max);
IVM_STATIC_ASSERT(sizeof(ivm_frame) == IVM_ORIG_STRIDE, frame_size);
IVM_STATIC_ASSERT(sizeof(ivm_record9) == IVM_RECORD_IVM9_STRIDE, record9_size);
IVM_STATIC_ASSERT(sizeof(ivm_record12) == IVM_RECORD_IVM12_STRIDE, record12_size);
IVM_STATIC_ASSERT(sizeof(ivm_bvh_header) == IVM_BVH_STRIDE, bvh_header_size);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_header, top_node_count) == IVM_BVH_HEADER_TOP_NODE_COUNT_OFFSET, bvh_header_top);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_header, cluster_refs) == IVM_BVH_HEADER_CLUSTER_REFS_OFFSET, bvh_header_refs);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_header, max_leaf_triangles) == IVM_BVH_HEADER_MAX_LEAF_OFFSET, bvh_header_leaf);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_header, top_depth) == IVM_BVH_HEADER_TOP_DEPTH_OFFSET, bvh_header_top_depth);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_header, bottom_depth) == IVM_BVH_HEADER_BOTTOM_DEPTH_OFFSET, bvh_header_depth);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_header, bounds_lo) == IVM_BVH_HEADER_BOUNDS_LO_OFFSET, bvh_header_lo);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_header, bounds_hi) == IVM_BVH_HEADER_BOUNDS_HI_OFFSET, bvh_header_hi);
IVM_STATIC_ASSERT(sizeof(ivm_bvh_node) == IVM_BVH_STRIDE, bvh_node_size);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_node, bounds_lo[1]) == IVM_BVH_NODE_LO_Y_OFFSET, bvh_node_lo_y);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_node, bounds_lo[2]) == IVM_BVH_NODE_LO_Z_OFFSET, bvh_node_lo_z);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_node, bounds_hi) == IVM_BVH_NODE_HI_X_OFFSET, bvh_node_hi_x);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_node, bounds_hi[1]) == IVM_BVH_NODE_HI_Y_OFFSET, bvh_node_hi_y);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_node, bounds_hi[2]) == IVM_BVH_NODE_HI_Z_OFFSET, bvh_node_hi_z);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_node, child) == IVM_BVH_NODE_CHILD_OFFSET, bvh_node_child);
IVM_STATIC_ASSERT(offsetof(ivm_bvh_node, meta) == IVM_BVH_NODE_META_OFFSET, bvh_node_meta);
IVM_STATIC_ASSERT(sizeof(float) == 4 && sizeof(double) == 8, ieee_sizes);

#endif /* IVM_GLSL */
#endif /* IVM_H */

/* ============================================================================================= */
/* API readers can stop here. Implementation follows.                                             */
/* ============================================================================================= */

#if defined(IVM_LOADER_IMPLEMENTATION) && !defined(IVM_GLSL) && !defined(IVM_LOADER_IMPLEMENTED)
#define IVM_LOADER_IMPLEMENTED

#include <string.h>

#if (defined(__GNUC__) || defined(__clang__)) && defined(__x86_64__)
#define IVM__HAVE_SSE42_CRC 1
#endif

/* ---- results ------------------------------------------------------------------------------- */

const char* ivm_result_name(ivm_result result) {
    switch (result) {
#define IVM_X_NAME(name, rule, text) \
    case name: return #name;
        IVM_RESULT_LIST(IVM_X_NAME)
#undef IVM_X_NAME
    default: return "IVM_UNKNOWN_RESULT";
    }
}

const char* ivm_result_string(ivm_result result) {
    switch (result) {
#define IVM_X_TEXT(name, rule, text) \
    case name: return text;
        IVM_RESULT_LIST(IVM_X_TEXT)
#undef IVM_X_TEXT
    default: return "unknown result";
    }
}

uint32_t ivm_result_rule(ivm_result result) {
    switch (result) {
#define IVM_X_RULE(name, rule, text) \
    case name: return rule;
        IVM_RESULT_LIST(IVM_X_RULE)
#undef IVM_X_RULE
    default: return 0;
    }
}

void ivm_section_type_name(uint32_t type, char out[5]) {
    int i;
    for (i = 0; i < 4; ++i) {
        unsigned c = (type >> (8 * i)) & 0xFFu;
        out[i] = (c >= 0x20u && c < 0x7Fu) ? (char)c : '?';
    }
    out[4] = '\0';
}

/* ---- CRC-32C ------------------------------------------------------------------------------- */

static const uint32_t ivm__crc32c_table[256] = {
    0x00000000u, 0xF26B8303u, 0xE13B70F7u, 0x1350F3F4u, 0xC79A971Fu, 0x35F1141Cu, 0x26A1E7E8u, 0xD4CA64EBu,
    0x8AD958CFu, 0x78B2DBCCu, 0x6BE22838u, 0x9989AB3Bu, 0x4D43CFD0u, 0xBF284CD3u, 0xAC78BF27u, 0x5E133C24u,
    0x105EC76Fu, 0xE235446Cu, 0xF165B798u, 0x030E349Bu, 0xD7C45070u, 0x25AFD373u, 0x36FF2087u, 0xC494A384u,
    0x9A879FA0u, 0x68EC1CA3u, 0x7BBCEF57u, 0x89D76C54u, 0x5D1D08BFu, 0xAF768BBCu, 0xBC267848u, 0x4E4DFB4Bu,
    0x20BD8EDEu, 0xD2D60DDDu, 0xC186FE29u, 0x33ED7D2Au, 0xE72719C1u, 0x154C9AC2u, 0x061C6936u, 0xF477EA35u,
    0xAA64D611u, 0x580F5512u, 0x4B5FA6E6u, 0xB93425E5u, 0x6DFE410Eu, 0x9F95C20Du, 0x8CC531F9u, 0x7EAEB2FAu,
    0x30E349B1u, 0xC288CAB2u, 0xD1D83946u, 0x23B3BA45u, 0xF779DEAEu, 0x05125DADu, 0x1642AE59u, 0xE4292D5Au,
    0xBA3A117Eu, 0x4851927Du, 0x5B016189u, 0xA96AE28Au, 0x7DA08661u, 0x8FCB0562u, 0x9C9BF696u, 0x6EF07595u,
    0x417B1DBCu, 0xB3109EBFu, 0xA0406D4Bu, 0x522BEE48u, 0x86E18AA3u, 0x748A09A0u, 0x67DAFA54u, 0x95B17957u,
    0xCBA24573u, 0x39C9C670u, 0x2A993584u, 0xD8F2B687u, 0x0C38D26Cu, 0xFE53516Fu, 0xED03A29Bu, 0x1F682198u,
    0x5125DAD3u, 0xA34E59D0u, 0xB01EAA24u, 0x42752927u, 0x96BF4DCCu, 0x64D4CECFu, 0x77843D3Bu, 0x85EFBE38u,
    0xDBFC821Cu, 0x2997011Fu, 0x3AC7F2EBu, 0xC8AC71E8u, 0x1C661503u, 0xEE0D9600u, 0xFD5D65F4u, 0x0F36E6F7u,
    0x61C69362u, 0x93AD1061u, 0x80FDE395u, 0x72966096u, 0xA65C047Du, 0x5437877Eu, 0x4767748Au, 0xB50CF789u,
    0xEB1FCBADu, 0x197448AEu, 0x0A24BB5Au, 0xF84F3859u, 0x2C855CB2u, 0xDEEEDFB1u, 0xCDBE2C45u, 0x3FD5AF46u,
    0x7198540Du, 0x83F3D70Eu, 0x90A324FAu, 0x62C8A7F9u, 0xB602C312u, 0x44694011u, 0x5739B3E5u, 0xA55230E6u,
    0xFB410CC2u, 0x092A8FC1u, 0x1A7A7C35u, 0xE811FF36u, 0x3CDB9BDDu, 0xCEB018DEu, 0xDDE0EB2Au, 0x2F8B6829u,
    0x82F63B78u, 0x709DB87Bu, 0x63CD4B8Fu, 0x91A6C88Cu, 0x456CAC67u, 0xB7072F64u, 0xA457DC90u, 0x563C5F93u,
    0x082F63B7u, 0xFA44E0B4u, 0xE9141340u, 0x1B7F9043u, 0xCFB5F4A8u, 0x3DDE77ABu, 0x2E8E845Fu, 0xDCE5075Cu,
    0x92A8FC17u, 0x60C37F14u, 0x73938CE0u, 0x81F80FE3u, 0x55326B08u, 0xA759E80Bu, 0xB4091BFFu, 0x466298FCu,
    0x1871A4D8u, 0xEA1A27DBu, 0xF94AD42Fu, 0x0B21572Cu, 0xDFEB33C7u, 0x2D80B0C4u, 0x3ED04330u, 0xCCBBC033u,
    0xA24BB5A6u, 0x502036A5u, 0x4370C551u, 0xB11B4652u, 0x65D122B9u, 0x97BAA1BAu, 0x84EA524Eu, 0x7681D14Du,
    0x2892ED69u, 0xDAF96E6Au, 0xC9A99D9Eu, 0x3BC21E9Du, 0xEF087A76u, 0x1D63F975u, 0x0E330A81u, 0xFC588982u,
    0xB21572C9u, 0x407EF1CAu, 0x532E023Eu, 0xA145813Du, 0x758FE5D6u, 0x87E466D5u, 0x94B49521u, 0x66DF1622u,
    0x38CC2A06u, 0xCAA7A905u, 0xD9F75AF1u, 0x2B9CD9F2u, 0xFF56BD19u, 0x0D3D3E1Au, 0x1E6DCDEEu, 0xEC064EEDu,
    0xC38D26C4u, 0x31E6A5C7u, 0x22B65633u, 0xD0DDD530u, 0x0417B1DBu, 0xF67C32D8u, 0xE52CC12Cu, 0x1747422Fu,
    0x49547E0Bu, 0xBB3FFD08u, 0xA86F0EFCu, 0x5A048DFFu, 0x8ECEE914u, 0x7CA56A17u, 0x6FF599E3u, 0x9D9E1AE0u,
    0xD3D3E1ABu, 0x21B862A8u, 0x32E8915Cu, 0xC083125Fu, 0x144976B4u, 0xE622F5B7u, 0xF5720643u, 0x07198540u,
    0x590AB964u, 0xAB613A67u, 0xB831C993u, 0x4A5A4A90u, 0x9E902E7Bu, 0x6CFBAD78u, 0x7FAB5E8Cu, 0x8DC0DD8Fu,
    0xE330A81Au, 0x115B2B19u, 0x020BD8EDu, 0xF0605BEEu, 0x24AA3F05u, 0xD6C1BC06u, 0xC5914FF2u, 0x37FACCF1u,
    0x69E9F0D5u, 0x9B8273D6u, 0x88D28022u, 0x7AB90321u, 0xAE7367CAu, 0x5C18E4C9u, 0x4F48173Du, 0xBD23943Eu,
    0xF36E6F75u, 0x0105EC76u, 0x12551F82u, 0xE03E9C81u, 0x34F4F86Au, 0xC69F7B69u, 0xD5CF889Du, 0x27A40B9Eu,
    0x79B737BAu, 0x8BDCB4B9u, 0x988C474Du, 0x6AE7C44Eu, 0xBE2DA0A5u, 0x4C4623A6u, 0x5F16D052u, 0xAD7D5351u,
};

static uint32_t ivm__crc32c_portable(uint32_t state, const uint8_t* p, size_t n) {
    while (n--) state = ivm__crc32c_table[(state ^ *p++) & 0xFFu] ^ (state >> 8);
    return state;
}

#ifdef IVM__HAVE_SSE42_CRC
/* The SSE4.2 crc32 instruction computes exactly this polynomial, 8 bytes per instruction. Three
 * independent streams would hide its 3-cycle latency; one stream already gives several GB/s. */
__attribute__((target("sse4.2"))) static uint32_t ivm__crc32c_sse42(uint32_t state, const uint8_t* p, size_t n) {
    uint64_t s = state;
    while (n && ((uintptr_t)p & 7u)) {
        s = __builtin_ia32_crc32qi((uint32_t)s, *p++);
        --n;
    }
    while (n >= 32) {
        uint64_t w0, w1, w2, w3;
        memcpy(&w0, p, 8);
        memcpy(&w1, p + 8, 8);
        memcpy(&w2, p + 16, 8);
        memcpy(&w3, p + 24, 8);
        s = __builtin_ia32_crc32di(s, w0);
        s = __builtin_ia32_crc32di(s, w1);
        s = __builtin_ia32_crc32di(s, w2);
        s = __builtin_ia32_crc32di(s, w3);
        p += 32;
        n -= 32;
    }
    while (n >= 8) {
        uint64_t w;
        memcpy(&w, p, 8);
        s = __builtin_ia32_crc32di(s, w);
        p += 8;
        n -= 8;
    }
    while (n--) s = __builtin_ia32_crc32qi((uint32_t)s, *p++);
    return (uint32_t)s;
}
#endif

uint32_t ivm_crc32c(uint32_t crc, const void* data, size_t size) {
    uint32_t state = crc ^ 0xFFFFFFFFu;
    const uint8_t* p = (const uint8_t*)data;
    if (!p || !size) return crc;
#ifdef IVM__HAVE_SSE42_CRC
    if (__builtin_cpu_supports("sse4.2")) return ivm__crc32c_sse42(state, p, size) ^ 0xFFFFFFFFu;
#endif
    return ivm__crc32c_portable(state, p, size) ^ 0xFFFFFFFFu;
}

/* ---- little-endian field access ------------------------------------------------------------ */

static uint16_t ivm__u16(const uint8_t* p) {
    uint16_t v;
    memcpy(&v, p, 2);
    return v;
}
static uint32_t ivm__u32(const uint8_t* p) {
    uint32_t v;
    memcpy(&v, p, 4);
    return v;
}
static uint64_t ivm__u64(const uint8_t* p) {
    uint64_t v;
    memcpy(&v, p, 8);
    return v;
}

static int ivm__host_is_little_endian(void) {
    const uint16_t one = 1;
    uint8_t first;
    memcpy(&first, &one, 1);
    return first == 1;
}

static ivm_result ivm__fail(ivm_diagnostic* diag, ivm_result r, uint32_t type, uint64_t offset, uint64_t element) {
    if (diag) {
        diag->result = r;
        diag->section_type = type;
        diag->byte_offset = offset;
        diag->element = element;
    }
    return r;
}

/* ---- structural parse ---------------------------------------------------------------------- */

/* What version 1.0 says about each known section: stride, whether it must be present, and which
 * other section's count it must match (0: none). */
typedef struct ivm__known_section {
    uint32_t type;
    uint32_t stride; /* 0: depends on format (IVMR) or free (BVHN, META) */
    int required;
    uint32_t count_like; /* its count must equal this section's count */
} ivm__known_section;

static const ivm__known_section ivm__known[] = {
    {IVM_SECTION_TRIS, IVM_TRIS_STRIDE, 1, 0},
    {IVM_SECTION_IVMR, 0, 1, IVM_SECTION_TRIS},
    {IVM_SECTION_VPOS, IVM_VPOS_STRIDE, 1, 0},
    {IVM_SECTION_CLUS, IVM_CLUS_STRIDE, 1, 0},
    {IVM_SECTION_ORIG, IVM_ORIG_STRIDE, 1, 0},
    {IVM_SECTION_TFLG, IVM_TFLG_STRIDE, 1, IVM_SECTION_TRIS},
    {IVM_SECTION_TSRC, IVM_TSRC_STRIDE, 1, IVM_SECTION_TRIS},
    {IVM_SECTION_VSRC, IVM_VSRC_STRIDE, 0, IVM_SECTION_VPOS},
    {IVM_SECTION_VNRM, IVM_VNRM_STRIDE, 0, IVM_SECTION_VPOS},
    {IVM_SECTION_VUV0, IVM_VUV0_STRIDE, 0, IVM_SECTION_VPOS},
    {IVM_SECTION_TERR, IVM_TERR_STRIDE, 0, IVM_SECTION_TRIS},
    {IVM_SECTION_BVHN, 0, 0, 0},
    {IVM_SECTION_META, IVM_META_STRIDE, 0, 0},
};
#define IVM__KNOWN_COUNT (sizeof(ivm__known) / sizeof(ivm__known[0]))

static int ivm__known_index(uint32_t type) {
    unsigned i;
    for (i = 0; i < IVM__KNOWN_COUNT; ++i)
        if (ivm__known[i].type == type) return (int)i;
    return -1;
}

static void ivm__read_entry(const uint8_t* e, ivm_section_entry* out) {
    out->type = ivm__u32(e + 0);
    out->flags = ivm__u32(e + 4);
    out->offset = ivm__u64(e + 8);
    out->size = ivm__u64(e + 16);
    out->count = ivm__u64(e + 24);
    out->stride = ivm__u32(e + 32);
    out->format = ivm__u32(e + 36);
    out->checksum = ivm__u32(e + 40);
    out->reserved = ivm__u32(e + 44);
}

ivm_result ivm_parse(const void* data, size_t size, ivm_file* file, ivm_diagnostic* diag) {
    static const uint8_t identifier[8] = IVM_IDENTIFIER_BYTES;
    const uint8_t* b = (const uint8_t*)data;
    ivm_section_entry found[IVM__KNOWN_COUNT];
    int present[IVM__KNOWN_COUNT];
    uint64_t file_size, table_end, prev_end;
    uint32_t section_count, i;
    unsigned k;

    if (diag) {
        diag->result = IVM_OK;
        diag->section_type = 0;
        diag->byte_offset = IVM_NO_LOCATION;
        diag->element = IVM_NO_LOCATION;
    }
    if (!file) return ivm__fail(diag, IVM_ERROR_INVALID_ARGUMENT, 0, IVM_NO_LOCATION, IVM_NO_LOCATION);
    memset(file, 0, sizeof(*file));
    if (!b && size) return ivm__fail(diag, IVM_ERROR_INVALID_ARGUMENT, 0, IVM_NO_LOCATION, IVM_NO_LOCATION);
    if (!ivm__host_is_little_endian())
        return ivm__fail(diag, IVM_ERROR_UNSUPPORTED_PLATFORM, 0, IVM_NO_LOCATION, IVM_NO_LOCATION);
    if ((uintptr_t)b & 7u) return ivm__fail(diag, IVM_ERROR_MISALIGNED_BUFFER, 0, IVM_NO_LOCATION, IVM_NO_LOCATION);

    /* Rule 1: identifier; a prefix of it that stops early is a truncation (rule 2). */
    for (k = 0; k < 8; ++k) {
        if (k >= size) return ivm__fail(diag, IVM_ERROR_TRUNCATED, 0, size, IVM_NO_LOCATION);
        if (b[k] != identifier[k]) return ivm__fail(diag, IVM_ERROR_BAD_IDENTIFIER, 0, k, IVM_NO_LOCATION);
    }
    if (size < IVM_HEADER_SIZE) return ivm__fail(diag, IVM_ERROR_TRUNCATED, 0, size, IVM_NO_LOCATION);

    /* Rule 3: the version fields stay at bytes 8..11 in every version, so they are read first. */
    if (ivm__u16(b + 8) != IVM_FORMAT_VERSION_MAJOR)
        return ivm__fail(diag, IVM_ERROR_UNSUPPORTED_VERSION, 0, 8, IVM_NO_LOCATION);

    /* Rule 4, then rule 5: every header field is trusted only after its checksum. */
    if (ivm_crc32c(0, b, 60) != ivm__u32(b + 60))
        return ivm__fail(diag, IVM_ERROR_HEADER_CHECKSUM, 0, 60, IVM_NO_LOCATION);
    if (ivm__u32(b + 12) != IVM_HEADER_SIZE) return ivm__fail(diag, IVM_ERROR_BAD_HEADER, 0, 12, IVM_NO_LOCATION);
    if (ivm__u64(b + 24) != IVM_HEADER_SIZE) return ivm__fail(diag, IVM_ERROR_BAD_HEADER, 0, 24, IVM_NO_LOCATION);
    if (ivm__u32(b + 36) != IVM_SECTION_ENTRY_SIZE)
        return ivm__fail(diag, IVM_ERROR_BAD_HEADER, 0, 36, IVM_NO_LOCATION);
    if (ivm__u32(b + 40) != 0) return ivm__fail(diag, IVM_ERROR_BAD_HEADER, 0, 40, IVM_NO_LOCATION);
    for (k = 48; k < 60; k += 4)
        if (ivm__u32(b + k) != 0) return ivm__fail(diag, IVM_ERROR_BAD_HEADER, 0, k, IVM_NO_LOCATION);
    section_count = ivm__u32(b + 32);
    if (section_count > IVM_MAX_SECTIONS) return ivm__fail(diag, IVM_ERROR_BAD_HEADER, 0, 32, IVM_NO_LOCATION);

    /* Rules 2 and 6: the declared size is the buffer's size, no more and no less. */
    file_size = ivm__u64(b + 16);
    if (file_size > size) return ivm__fail(diag, IVM_ERROR_TRUNCATED, 0, 16, IVM_NO_LOCATION);
    if (file_size < size) return ivm__fail(diag, IVM_ERROR_TRAILING_BYTES, 0, 16, IVM_NO_LOCATION);
    table_end = IVM_HEADER_SIZE + (uint64_t)section_count * IVM_SECTION_ENTRY_SIZE;
    if (table_end > file_size) return ivm__fail(diag, IVM_ERROR_TRUNCATED, 0, 32, IVM_NO_LOCATION);

    /* Rule 7. */
    if (ivm_crc32c(0, b + IVM_HEADER_SIZE, (size_t)(table_end - IVM_HEADER_SIZE)) != ivm__u32(b + 44))
        return ivm__fail(diag, IVM_ERROR_TABLE_CHECKSUM, 0, 44, IVM_NO_LOCATION);

    /* Rules 8 to 15, entry by entry, in table order. */
    memset(present, 0, sizeof(present));
    prev_end = table_end;
    for (i = 0; i < section_count; ++i) {
        const uint64_t at = IVM_HEADER_SIZE + (uint64_t)i * IVM_SECTION_ENTRY_SIZE;
        ivm_section_entry e;
        int known;
        ivm__read_entry(b + at, &e);
        if ((e.flags & ~IVM_SECTION_FLAG_REQUIRED) || e.reserved)
            return ivm__fail(diag, IVM_ERROR_BAD_SECTION_ENTRY, e.type, at + 4, i);
        if (e.stride == 0 ? e.count != 0 && e.size != 0
                          : (e.count > UINT64_MAX / e.stride || e.count * e.stride != e.size))
            return ivm__fail(diag, IVM_ERROR_SECTION_SIZE, e.type, at + 16, i);
        if (e.stride == 0 && e.size != 0) return ivm__fail(diag, IVM_ERROR_SECTION_SIZE, e.type, at + 16, i);
        if (e.size == 0) {
            if (e.offset != 0) return ivm__fail(diag, IVM_ERROR_SECTION_BOUNDS, e.type, at + 8, i);
        } else {
            if (e.offset < table_end || e.offset > file_size || e.size > file_size - e.offset)
                return ivm__fail(diag, IVM_ERROR_SECTION_BOUNDS, e.type, at + 8, i);
            if (e.offset % IVM_PAYLOAD_ALIGNMENT)
                return ivm__fail(diag, IVM_ERROR_SECTION_ALIGNMENT, e.type, at + 8, i);
            if (e.offset < prev_end) return ivm__fail(diag, IVM_ERROR_SECTION_OVERLAP, e.type, at + 8, i);
            prev_end = e.offset + e.size;
        }
        /* Rule 13: no type twice. The table is at most 256 entries, so a quadratic scan is cheap. */
        {
            uint32_t j;
            for (j = 0; j < i; ++j)
                if (ivm__u32(b + IVM_HEADER_SIZE + (uint64_t)j * IVM_SECTION_ENTRY_SIZE) == e.type)
                    return ivm__fail(diag, IVM_ERROR_DUPLICATE_SECTION, e.type, at, i);
        }
        known = ivm__known_index(e.type);
        if (known < 0) {
            if (e.flags & IVM_SECTION_FLAG_REQUIRED)
                return ivm__fail(diag, IVM_ERROR_UNKNOWN_REQUIRED_SECTION, e.type, at, i);
            continue; /* unknown optional sections are skipped */
        }
        /* Rule 15: the layout of a known section. */
        if (e.type == IVM_SECTION_IVMR) {
            if (!((e.format == IVM_RECORD_IVM9 && e.stride == IVM_RECORD_IVM9_STRIDE) ||
                  (e.format == IVM_RECORD_IVM12 && e.stride == IVM_RECORD_IVM12_STRIDE)))
                return ivm__fail(diag, IVM_ERROR_SECTION_LAYOUT, e.type, at + 32, i);
        } else if (e.type == IVM_SECTION_BVHN) {
            /* Formats IVM_BVH_FORMAT_WIDE8 (1.1) and IVM_BVH_FORMAT_WIDE8_FLAT (1.2) are defined: a header
             * element and 256-byte nodes. Any other format is ignored, as 1.0 readers ignore every BVHN,
             * so 1.x can add variants. */
            if ((e.format == IVM_BVH_FORMAT_WIDE8 || e.format == IVM_BVH_FORMAT_WIDE8_FLAT) &&
                (e.stride != IVM_BVH_STRIDE || e.count < 1 || e.count > UINT32_MAX))
                return ivm__fail(diag, IVM_ERROR_SECTION_LAYOUT, e.type, at + 32, i);
        } else if (e.stride != ivm__known[known].stride || e.format != 0) {
            return ivm__fail(diag, IVM_ERROR_SECTION_LAYOUT, e.type, at + 32, i);
        }
        present[known] = 1;
        found[known] = e;
    }

    /* Rule 16: required sections. */
    for (k = 0; k < IVM__KNOWN_COUNT; ++k)
        if (ivm__known[k].required && !present[k])
            return ivm__fail(diag, IVM_ERROR_MISSING_SECTION, ivm__known[k].type, IVM_NO_LOCATION, IVM_NO_LOCATION);

    /* Rule 17: counts agree; triangles, vertices and clusters fit in uint32; one frame. */
    for (k = 0; k < IVM__KNOWN_COUNT; ++k) {
        int other;
        if (!present[k] || !ivm__known[k].count_like) continue;
        other = ivm__known_index(ivm__known[k].count_like);
        if (found[k].count != found[other].count)
            return ivm__fail(diag, IVM_ERROR_COUNT_MISMATCH, ivm__known[k].type, IVM_NO_LOCATION, IVM_NO_LOCATION);
    }
    {
        const ivm_section_entry* tris = &found[ivm__known_index(IVM_SECTION_TRIS)];
        const ivm_section_entry* vpos = &found[ivm__known_index(IVM_SECTION_VPOS)];
        const ivm_section_entry* clus = &found[ivm__known_index(IVM_SECTION_CLUS)];
        const ivm_section_entry* orig = &found[ivm__known_index(IVM_SECTION_ORIG)];
        const ivm_section_entry* ivmr = &found[ivm__known_index(IVM_SECTION_IVMR)];
        if (tris->count > UINT32_MAX)
            return ivm__fail(diag, IVM_ERROR_COUNT_MISMATCH, IVM_SECTION_TRIS, IVM_NO_LOCATION, IVM_NO_LOCATION);
        if (vpos->count > UINT32_MAX)
            return ivm__fail(diag, IVM_ERROR_COUNT_MISMATCH, IVM_SECTION_VPOS, IVM_NO_LOCATION, IVM_NO_LOCATION);
        if (clus->count > (tris->count ? tris->count : 1u) || (tris->count > 0 && clus->count == 0))
            return ivm__fail(diag, IVM_ERROR_COUNT_MISMATCH, IVM_SECTION_CLUS, IVM_NO_LOCATION, IVM_NO_LOCATION);
        if (orig->count != 1)
            return ivm__fail(diag, IVM_ERROR_COUNT_MISMATCH, IVM_SECTION_ORIG, IVM_NO_LOCATION, IVM_NO_LOCATION);

        file->bytes = b;
        file->size = file_size;
        file->version_major = ivm__u16(b + 8);
        file->version_minor = ivm__u16(b + 10);
        file->section_count = section_count;
        file->triangle_count = (uint32_t)tris->count;
        file->vertex_count = (uint32_t)vpos->count;
        file->cluster_count = (uint32_t)clus->count;
        file->record_format = ivmr->format;
        file->record_floats = ivmr->stride / 4u;
    }
#define IVM__VIEW(type_code, member, ctype)                                                          \
    do {                                                                                             \
        int idx_ = ivm__known_index(type_code);                                                      \
        if (present[idx_] && found[idx_].size) file->member = (ctype)(const void*)(b + found[idx_].offset); \
    } while (0)
    IVM__VIEW(IVM_SECTION_TRIS, indices, const uint32_t*);
    IVM__VIEW(IVM_SECTION_IVMR, records, const float*);
    IVM__VIEW(IVM_SECTION_VPOS, positions, const float*);
    IVM__VIEW(IVM_SECTION_CLUS, clusters, const ivm_cluster*);
    IVM__VIEW(IVM_SECTION_ORIG, frame, const ivm_frame*);
    IVM__VIEW(IVM_SECTION_TFLG, triangle_flags, const uint8_t*);
    IVM__VIEW(IVM_SECTION_TSRC, source_triangles, const uint32_t*);
    IVM__VIEW(IVM_SECTION_VSRC, source_vertices, const uint32_t*);
    IVM__VIEW(IVM_SECTION_VNRM, normals, const float*);
    IVM__VIEW(IVM_SECTION_VUV0, texcoords, const float*);
    IVM__VIEW(IVM_SECTION_TERR, error_bounds, const float*);
    IVM__VIEW(IVM_SECTION_BVHN, bvh_nodes, const uint8_t*);
    IVM__VIEW(IVM_SECTION_META, metadata, const char*);
#undef IVM__VIEW
    {
        int bvh = ivm__known_index(IVM_SECTION_BVHN), meta = ivm__known_index(IVM_SECTION_META);
        if (present[bvh]) file->bvh_nodes_size = found[bvh].size;
        if (present[bvh] && (found[bvh].format == IVM_BVH_FORMAT_WIDE8 || found[bvh].format == IVM_BVH_FORMAT_WIDE8_FLAT)) {
            file->bvh = (const ivm_bvh_header*)(const void*)(b + found[bvh].offset);
            file->bvh_elements = (const ivm_bvh_node*)(const void*)(b + found[bvh].offset);
            file->bvh_element_count = (uint32_t)found[bvh].count;
            file->bvh_format = found[bvh].format;
        }
        if (present[meta]) file->metadata_size = found[meta].size;
    }
    return IVM_OK;
}

ivm_result ivm_section_at(const ivm_file* file, uint32_t index, ivm_section* section) {
    ivm_section_entry e;
    if (!file || !section || !file->bytes || index >= file->section_count) return IVM_ERROR_INVALID_ARGUMENT;
    ivm__read_entry(file->bytes + IVM_HEADER_SIZE + (uint64_t)index * IVM_SECTION_ENTRY_SIZE, &e);
    section->type = e.type;
    section->flags = e.flags;
    section->offset = e.offset;
    section->size = e.size;
    section->count = e.count;
    section->stride = e.stride;
    section->format = e.format;
    section->checksum = e.checksum;
    section->data = e.size ? (const void*)(file->bytes + e.offset) : NULL;
    return IVM_OK;
}

int ivm_find_section(const ivm_file* file, uint32_t type, ivm_section* section) {
    uint32_t i;
    if (!file || !file->bytes) return 0;
    for (i = 0; i < file->section_count; ++i) {
        ivm_section s;
        if (ivm_section_at(file, i, &s) != IVM_OK) return 0;
        if (s.type == type) {
            if (section) *section = s;
            return 1;
        }
    }
    return 0;
}

/* ---- data validation ----------------------------------------------------------------------- */

/* Finite test on the bit pattern: immune to -ffast-math and needs no <math.h>. */
static int ivm__finite_bits(uint32_t bits) { return (bits & 0x7F800000u) != 0x7F800000u; }

static int ivm__all_finite(const float* v, uint64_t n, uint64_t* bad) {
    uint64_t i = 0, k;
    /* Blocks of 64 values with no exit inside, which compilers vectorize (the records alone are tens
     * of MB); a block that holds a non-finite value is searched again below for the first one. */
    for (; i + 64 <= n; i += 64) {
        uint32_t any = 0;
        for (k = 0; k < 64; ++k) {
            uint32_t bits;
            memcpy(&bits, &v[i + k], 4);
            any |= (bits & 0x7F800000u) == 0x7F800000u;
        }
        if (any) break;
    }
    for (; i < n; ++i) {
        uint32_t bits;
        memcpy(&bits, &v[i], 4);
        if (!ivm__finite_bits(bits)) {
            *bad = i;
            return 0;
        }
    }
    return 1;
}

static int ivm__finite_double(double d) {
    uint64_t bits;
    memcpy(&bits, &d, 8);
    return (bits & 0x7FF0000000000000ull) != 0x7FF0000000000000ull;
}

/* ---- BVHN validation (rules 27 to 29) ------------------------------------------------------ */

static int ivm__f32_bits_zero(const float* v) {
    uint32_t bits;
    memcpy(&bits, v, 4);
    return bits == 0;
}

/* Common checks of one node's slots: used slots first, empty slots all zero, boxes finite and
 * ordered. Returns the number of used slots (0 is an error for the caller) or -1 and sets *r. */
static int ivm__bvh_slots(const ivm_bvh_node* n, ivm_result* r) {
    int used = 0, seen_empty = 0;
    uint32_t s, k;
    for (s = 0; s < IVM_BVH_WIDTH; ++s) {
        if (n->child[s] == IVM_BVH_EMPTY) {
            seen_empty = 1;
            if (n->meta[s] != 0) break;
            for (k = 0; k < 3; ++k)
                if (!ivm__f32_bits_zero(&n->bounds_lo[k][s]) || !ivm__f32_bits_zero(&n->bounds_hi[k][s])) break;
            if (k < 3) break;
            continue;
        }
        if (seen_empty) break;
        for (k = 0; k < 3; ++k) {
            uint32_t lo, hi;
            memcpy(&lo, &n->bounds_lo[k][s], 4);
            memcpy(&hi, &n->bounds_hi[k][s], 4);
            if (!ivm__finite_bits(lo) || !ivm__finite_bits(hi) || !(n->bounds_lo[k][s] <= n->bounds_hi[k][s])) {
                *r = IVM_ERROR_BVH_BOUNDS;
                return -1;
            }
        }
        ++used;
    }
    if (s < IVM_BVH_WIDTH || used == 0) {
        *r = IVM_ERROR_BVH_STRUCTURE;
        return -1;
    }
    return used;
}

/* Whether every used slot box of node `inner` lies in slot `s` of `parent`, both in one frame. A NaN
 * fails every comparison, so an unchecked child box cannot pass. */
static int ivm__bvh_contains(const ivm_bvh_node* parent, uint32_t s, const ivm_bvh_node* inner) {
    uint32_t c, k;
    for (c = 0; c < IVM_BVH_WIDTH && inner->child[c] != IVM_BVH_EMPTY; ++c)
        for (k = 0; k < 3; ++k)
            if (!(inner->bounds_lo[k][c] >= parent->bounds_lo[k][s] && inner->bounds_hi[k][c] <= parent->bounds_hi[k][s]))
                return 0;
    return 1;
}

/* Triangles [from, to) are all degenerate (they need no leaf). */
static int ivm__all_degenerate(const ivm_file* f, uint64_t from, uint64_t to, uint64_t* bad) {
    uint64_t t;
    for (t = from; t < to; ++t)
        if (!(f->triangle_flags[t] & IVM_TRI_DEGENERATE)) {
            *bad = t;
            return 0;
        }
    return 1;
}

/* One bottom-level tree rooted at `root` for cluster `c`: breadth-first links, leaves that tile the
 * cluster's triangles from its first one on, boxes that hold the leaves' vertices. *end gets the
 * element after the tree's last node, *depth its number of levels. */
static ivm_result ivm__bvh_bottom(const ivm_file* f, uint32_t root, uint32_t c, uint32_t* end, uint32_t* depth,
                                  uint32_t* max_leaf, uint64_t* where) {
    const ivm_bvh_node* nodes = f->bvh_elements;
    const uint32_t count = f->bvh_element_count;
    const ivm_cluster* cl = &f->clusters[c];
    const uint64_t last = (uint64_t)cl->first_triangle + cl->triangle_count;
    uint64_t next_triangle = cl->first_triangle;
    uint32_t next_node = root + 1, level_end = root, levels = 1, i;
    ivm_result r = IVM_OK;
    if (last > f->triangle_count) { /* clusters unchecked by the caller: stay inside the arrays */
        *where = root;
        return IVM_ERROR_BVH_LEAVES;
    }
    for (i = root; i < next_node; ++i) {
        const ivm_bvh_node* n = &nodes[i];
        int used, s;
        *where = i;
        if (i > level_end) {
            ++levels;
            level_end = next_node - 1;
        }
        if (levels > IVM_BVH_MAX_DEPTH) return IVM_ERROR_BVH_STRUCTURE;
        used = ivm__bvh_slots(n, &r);
        if (used < 0) return r;
        for (s = 0; s < used; ++s) {
            const uint32_t child = n->child[s], meta = n->meta[s];
            if (meta == IVM_BVH_META_INNER) {
                if (child != next_node || child >= count) return IVM_ERROR_BVH_STRUCTURE;
                ++next_node;
                if (!ivm__bvh_contains(n, (uint32_t)s, &nodes[child])) return IVM_ERROR_BVH_BOUNDS;
            } else if (meta & IVM_BVH_META_CLUSTER || meta > f->bvh->max_leaf_triangles) {
                return IVM_ERROR_BVH_STRUCTURE;
            } else {
                uint64_t t;
                if (child != next_triangle || meta > last - next_triangle) return IVM_ERROR_BVH_LEAVES;
                next_triangle += meta;
                if (meta > *max_leaf) *max_leaf = meta;
                for (t = child; t < next_triangle; ++t) {
                    uint32_t j, k;
                    if (f->triangle_flags[t] & IVM_TRI_DEGENERATE) continue; /* never hit, never boxed */
                    for (j = 0; j < 3; ++j) {
                        const uint32_t v = f->indices[3ull * t + j];
                        if (v >= f->vertex_count) {
                            *where = t;
                            return IVM_ERROR_INDEX_OUT_OF_RANGE;
                        }
                        for (k = 0; k < 3; ++k) {
                            const float p = f->positions[3ull * v + k];
                            if (!(p >= n->bounds_lo[k][s] && p <= n->bounds_hi[k][s])) return IVM_ERROR_BVH_BOUNDS;
                        }
                    }
                }
            }
        }
    }
    if (!ivm__all_degenerate(f, next_triangle, last, where)) return IVM_ERROR_BVH_LEAVES;
    *end = next_node;
    *depth = levels;
    return IVM_OK;
}

/* One node of a breadth-first scan of a tree from element 1 (format 1's top level, format 2's one
 * tree): counts the levels (level_end is the last node of the current one, next_node the next node a
 * link may name), checks the depth against the header, the node's slots, and for the root that the
 * header box holds its slot boxes. Returns the used slots, or -1 with *r and *element (0: the header). */
static int ivm__bvh_scan_node(const ivm_bvh_header* h, const ivm_bvh_node* n, uint32_t i, uint32_t next_node,
                              uint32_t* levels, uint32_t* level_end, ivm_result* r, uint64_t* element) {
    int used, s;
    uint32_t k;
    *element = i;
    if (i > *level_end) {
        ++*levels;
        *level_end = next_node - 1;
    }
    if (*levels > h->top_depth) {
        *r = IVM_ERROR_BVH_STRUCTURE;
        return -1;
    }
    used = ivm__bvh_slots(n, r);
    if (used < 0) return -1;
    if (i == 1)
        for (s = 0; s < used; ++s)
            for (k = 0; k < 3; ++k)
                if (!(n->bounds_lo[k][s] >= h->bounds_lo[k] && n->bounds_hi[k][s] <= h->bounds_hi[k])) {
                    *r = IVM_ERROR_BVH_BOUNDS;
                    *element = 0;
                    return -1;
                }
    return used;
}

/* Where format 2's first pass (element order) stands between two nodes: the next node a link may
 * name, the levels counted so far and the last node of the current one, the largest leaf seen. */
typedef struct ivm__bvh_scan {
    uint32_t next_node, levels, level_end, max_leaf;
} ivm__bvh_scan;

/* Format 2's first pass over nodes [from, to) while they are below st->next_node (breadth-first
 * links, slot kinds, leaves inside their cluster, boxes), from the state *st, which it advances.
 * *ended is set when the scan met st->next_node before `to`: no later node is linked. Every access is
 * bounded by the parsed sizes whatever *st holds, so a range can be checked from an assumed state. */
static ivm_result ivm__bvh_flat_nodes(const ivm_file* f, uint32_t from, uint32_t to, ivm__bvh_scan* st, int* ended,
                                      ivm_diagnostic* diag) {
    const ivm_bvh_header* h = f->bvh;
    const ivm_bvh_node* nodes = f->bvh_elements;
    const uint32_t count = f->bvh_element_count;
    uint32_t k, i;
    uint64_t where = 0;
    ivm_result r = IVM_OK;
#define IVM__BVH_FAIL(code, element) return ivm__fail(diag, code, IVM_SECTION_BVHN, IVM_NO_LOCATION, element)
    *ended = 0;
    for (i = from; i < to; ++i) {
        const ivm_bvh_node* n = &nodes[i];
        int s, used;
        if (i >= st->next_node) {
            *ended = 1;
            return IVM_OK;
        }
        used = ivm__bvh_scan_node(h, n, i, st->next_node, &st->levels, &st->level_end, &r, &where);
        if (used < 0) IVM__BVH_FAIL(r, where);
        for (s = 0; s < used; ++s) {
            const uint32_t child = n->child[s], meta = n->meta[s];
            if (meta == IVM_BVH_META_INNER) {
                if (child != st->next_node || child >= count) IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, i);
                ++st->next_node;
                if (!ivm__bvh_contains(n, (uint32_t)s, &nodes[child])) IVM__BVH_FAIL(IVM_ERROR_BVH_BOUNDS, i);
            } else if (meta & IVM_BVH_META_LEAF) {
                const uint32_t tris = (meta & IVM_BVH_LEAF_COUNT_MASK) + 1u;
                const uint32_t c = (meta & ~IVM_BVH_META_LEAF) >> IVM_BVH_LEAF_CLUSTER_SHIFT;
                const ivm_cluster* cl;
                uint64_t t;
                if (tris > h->max_leaf_triangles || c >= f->cluster_count) IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, i);
                cl = &f->clusters[c];
                /* Inside the cluster, and the cluster inside the file (without IVM_CHECK_CLUSTERS it may
                 * not be), so that the flags and indices below exist. */
                if (child < cl->first_triangle || (uint64_t)child + tris > (uint64_t)cl->first_triangle + cl->triangle_count ||
                    (uint64_t)cl->first_triangle + cl->triangle_count > f->triangle_count)
                    IVM__BVH_FAIL(IVM_ERROR_BVH_LEAVES, i);
                if (tris > st->max_leaf) st->max_leaf = tris;
                for (t = child; t < (uint64_t)child + tris; ++t) {
                    uint32_t j;
                    if (f->triangle_flags[t] & IVM_TRI_DEGENERATE) continue; /* never hit, never boxed */
                    for (j = 0; j < 3; ++j) {
                        const uint32_t v = f->indices[3ull * t + j];
                        if (v >= f->vertex_count) return ivm__fail(diag, IVM_ERROR_INDEX_OUT_OF_RANGE, IVM_SECTION_TRIS, IVM_NO_LOCATION, t);
                        for (k = 0; k < 3; ++k) {
                            /* The vertex in the mesh frame, in float64, against the float32 box. */
                            const double p = cl->origin[k] + (double)f->positions[3ull * v + k];
                            if (!(p >= (double)n->bounds_lo[k][s] && p <= (double)n->bounds_hi[k][s]))
                                IVM__BVH_FAIL(IVM_ERROR_BVH_BOUNDS, i);
                        }
                    }
                }
            } else {
                IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, i); /* meta neither inner nor a leaf */
            }
        }
    }
#undef IVM__BVH_FAIL
    return IVM_OK;
}

/* The inner links of a node as the first pass counts them when the node passes: the used slots
 * (those before the first empty one) whose meta is IVM_BVH_META_INNER. */
static uint32_t ivm__bvh_inner_links(const ivm_bvh_node* n) {
    uint32_t s, links = 0;
    for (s = 0; s < IVM_BVH_WIDTH && n->child[s] != IVM_BVH_EMPTY; ++s) links += n->meta[s] == IVM_BVH_META_INNER;
    return links;
}

/* The first pass in ranges of nodes on several threads (ivm_validate_parallel). The pass is serial
 * only through its state, and the state before node a, if every earlier node passes, follows from
 * the inner links of nodes [1, a): next_node is 2 plus their number, and the levels' last nodes
 * follow one from the other (the last node of a level is one less than the next_node met at its
 * first node). So: the links of each range counted at once, the state at each range's start derived
 * from them, the ranges checked at once, and their verdicts taken in element order: the first range
 * that fails, or in which the scan ends, is what the one serial scan meets first, because every
 * range before it passed whole, so its assumed state was the real one. Later ranges checked from a
 * state that was never reached; their verdicts are dropped. */
#define IVM__BVH_RANGES 64u
#define IVM__BVH_MIN_RANGE 256u /* nodes; fewer are not worth a task */
typedef struct ivm__bvh_range {
    uint32_t from, to, links;
    ivm__bvh_scan state; /* in: the state before `from` assumed; out: after the range */
    ivm_result result;
    int ended;
    ivm_diagnostic diag;
} ivm__bvh_range;
typedef struct ivm__bvh_ranges {
    const ivm_file* file;
    ivm__bvh_range* ranges;
} ivm__bvh_ranges;

static void ivm__bvh_count_task(void* arg, uint32_t index) {
    const ivm__bvh_ranges* job = (const ivm__bvh_ranges*)arg;
    ivm__bvh_range* g = &job->ranges[index];
    uint32_t i, links = 0;
    for (i = g->from; i < g->to; ++i) links += ivm__bvh_inner_links(&job->file->bvh_elements[i]);
    g->links = links;
}

static void ivm__bvh_scan_task(void* arg, uint32_t index) {
    const ivm__bvh_ranges* job = (const ivm__bvh_ranges*)arg;
    ivm__bvh_range* g = &job->ranges[index];
    g->result = ivm__bvh_flat_nodes(job->file, g->from, g->to, &g->state, &g->ended, &g->diag);
}

/* The first pass over every node, in ranges through `run`; *st gets the state after the last node
 * scanned. The same verdict and diagnostic as ivm__bvh_flat_nodes(1, count) from the initial state. */
static ivm_result ivm__bvh_flat_nodes_parallel(const ivm_file* f, ivm__bvh_scan* st, ivm_run_tasks run, void* context,
                                               ivm_diagnostic* diag) {
    ivm__bvh_range ranges[IVM__BVH_RANGES];
    ivm__bvh_ranges job;
    uint32_t ends[IVM_BVH_MAX_DEPTH + 2]; /* ends[k]: the last node of level k, if all nodes pass */
    const uint32_t count = f->bvh_element_count, nodes = count - 1;
    const uint32_t per = (nodes + IVM__BVH_RANGES - 1) / IVM__BVH_RANGES;
    const uint32_t size = per > IVM__BVH_MIN_RANGE ? per : IVM__BVH_MIN_RANGE;
    const uint32_t range_count = (nodes + size - 1) / size;
    uint32_t g, levels = 1, max_leaf = 0;
    job.file = f;
    job.ranges = ranges;
    for (g = 0; g < range_count; ++g) {
        ranges[g].from = 1 + g * size;
        ranges[g].to = g + 1 == range_count ? count : 1 + (g + 1) * size;
    }
    run(context, range_count, ivm__bvh_count_task, &job);
    /* next_node before each range. */
    ranges[0].state.next_node = 2;
    for (g = 1; g < range_count; ++g) ranges[g].state.next_node = ranges[g - 1].state.next_node + ranges[g - 1].links;
    /* The levels' last nodes: level 1 is node 1; a level's first node x = ends[k] + 1 meets
     * next_node = 2 + (links in [1, x)), so level k + 1 ends at that minus one. Deeper than top_depth,
     * or a level with no node, and the scan fails or ends there: no further level is needed. */
    ends[1] = 1;
    while (levels <= f->bvh->top_depth && ends[levels] < nodes) {
        const uint32_t x = ends[levels] + 1, r = (x - 1) / size;
        uint32_t i, next = ranges[r].state.next_node;
        for (i = ranges[r].from; i < x; ++i) next += ivm__bvh_inner_links(&f->bvh_elements[i]);
        if (next - 1 <= ends[levels]) break;
        ends[levels + 1] = next - 1;
        ++levels;
    }
    for (g = 0; g < range_count; ++g) {
        /* Before node a the scan is at the level of node a - 1 (node 1 starts the count at level 1). */
        const uint32_t before = ranges[g].from - 1 ? ranges[g].from - 1 : 1;
        uint32_t k = 1;
        while (k < levels && before > ends[k]) ++k;
        ranges[g].state.levels = k;
        ranges[g].state.level_end = ends[k];
        ranges[g].state.max_leaf = 0;
    }
    run(context, range_count, ivm__bvh_scan_task, &job);
    for (g = 0; g < range_count; ++g) {
        if (ranges[g].result != IVM_OK) {
            if (diag) *diag = ranges[g].diag;
            return ranges[g].result;
        }
        if (ranges[g].state.max_leaf > max_leaf) max_leaf = ranges[g].state.max_leaf;
        *st = ranges[g].state;
        if (ranges[g].ended) break;
    }
    st->max_leaf = max_leaf;
    return IVM_OK;
}

/* The nodes of a format 2 BVHN (format/SPEC.md 6.9.1), whose header ivm__validate_bvh has checked:
 * first the nodes in element order (ivm__bvh_flat_nodes), then the depth-first walk in slot order,
 * which must meet the leaves in ascending triangle order with only degenerate triangles between
 * them. The walk keeps, per level of the path below the root, the node and its next slot: at most
 * top_depth - 1 <= 63 pairs, on the C stack. */
static ivm_result ivm__validate_bvh_flat(const ivm_file* f, ivm_diagnostic* diag, ivm_run_tasks run, void* context) {
    const ivm_bvh_header* h = f->bvh;
    const ivm_bvh_node* nodes = f->bvh_elements;
    const uint32_t count = f->bvh_element_count;
    ivm__bvh_scan st = {2u, 1u, 1u, 0u};
    uint64_t where = 0, next_triangle = 0;
    ivm_result r;
    int ended;
#define IVM__BVH_FAIL(code, element) return ivm__fail(diag, code, IVM_SECTION_BVHN, IVM_NO_LOCATION, element)
    if (run && count - 1 >= 2 * IVM__BVH_MIN_RANGE)
        r = ivm__bvh_flat_nodes_parallel(f, &st, run, context, diag);
    else
        r = ivm__bvh_flat_nodes(f, 1, count, &st, &ended, diag);
    if (r != IVM_OK) return r;
    if (st.next_node != count || st.levels != h->top_depth || st.max_leaf != h->max_leaf_triangles)
        IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, 0);
    {
        /* The pass above made the nodes a tree of top_depth levels reached once each from node 1, so
         * the path below never holds more than top_depth - 1 pairs. */
        uint32_t path_node[IVM_BVH_MAX_DEPTH], path_slot[IVM_BVH_MAX_DEPTH];
        uint32_t depth = 0, node = 1, s = 0;
        for (;;) {
            const ivm_bvh_node* n = &nodes[node];
            if (s < IVM_BVH_WIDTH && n->child[s] != IVM_BVH_EMPTY) {
                const uint32_t child = n->child[s], meta = n->meta[s];
                ++s;
                if (meta == IVM_BVH_META_INNER) {
                    if (depth + 1 >= IVM_BVH_MAX_DEPTH) IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, node);
                    path_node[depth] = node;
                    path_slot[depth] = s;
                    ++depth;
                    node = child;
                    s = 0;
                } else {
                    if (child < next_triangle) IVM__BVH_FAIL(IVM_ERROR_BVH_LEAVES, node);
                    if (!ivm__all_degenerate(f, next_triangle, child, &where))
                        return ivm__fail(diag, IVM_ERROR_BVH_LEAVES, IVM_SECTION_TFLG, IVM_NO_LOCATION, where);
                    next_triangle = (uint64_t)child + (meta & IVM_BVH_LEAF_COUNT_MASK) + 1u;
                }
            } else {
                if (depth == 0) break;
                --depth;
                node = path_node[depth];
                s = path_slot[depth];
            }
        }
    }
    if (!ivm__all_degenerate(f, next_triangle, f->triangle_count, &where))
        return ivm__fail(diag, IVM_ERROR_BVH_LEAVES, IVM_SECTION_TFLG, IVM_NO_LOCATION, where);
#undef IVM__BVH_FAIL
    return IVM_OK;
}

static ivm_result ivm__validate_bvh(const ivm_file* f, ivm_diagnostic* diag, ivm_run_tasks run, void* context) {
    const ivm_bvh_header* h = f->bvh;
    const ivm_bvh_node* nodes = f->bvh_elements;
    const uint32_t count = f->bvh_element_count;
    uint32_t k, i, next_node = 2, level_end = 1, levels = 1, next_root, refs = 0, next_cluster = 0;
    uint32_t bottom_depth = 0, max_leaf = 0;
    uint64_t where = 0;
    ivm_result r = IVM_OK;
#define IVM__BVH_FAIL(code, element) return ivm__fail(diag, code, IVM_SECTION_BVHN, IVM_NO_LOCATION, element)
    if (h->width != IVM_BVH_WIDTH || h->reserved0[0] || h->reserved0[1] || h->top_node_count > count - 1 ||
        h->max_leaf_triangles > IVM_BVH_MAX_LEAF_TRIANGLES || h->top_depth > IVM_BVH_MAX_DEPTH ||
        h->bottom_depth > IVM_BVH_MAX_DEPTH)
        IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, 0);
    for (k = 0; k < 50; ++k)
        if (h->reserved1[k]) IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, 0);
    /* Format 2: every node is in the one tree, and there are no cluster references or bottom trees. */
    if (f->bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT && (h->top_node_count != count - 1 || h->cluster_refs || h->bottom_depth))
        IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, 0);
    if (h->top_node_count == 0) {
        /* Nothing traceable: no nodes, a zero header, and every triangle degenerate. */
        if (count != 1 || h->cluster_refs || h->max_leaf_triangles || h->top_depth || h->bottom_depth)
            IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, 0);
        for (k = 0; k < 3; ++k)
            if (!ivm__f32_bits_zero(&h->bounds_lo[k]) || !ivm__f32_bits_zero(&h->bounds_hi[k]))
                IVM__BVH_FAIL(IVM_ERROR_BVH_BOUNDS, 0);
        if (!ivm__all_degenerate(f, 0, f->triangle_count, &where))
            return ivm__fail(diag, IVM_ERROR_BVH_LEAVES, IVM_SECTION_TFLG, IVM_NO_LOCATION, where);
        return IVM_OK;
    }
    for (k = 0; k < 3; ++k) {
        uint32_t lo, hi;
        memcpy(&lo, &h->bounds_lo[k], 4);
        memcpy(&hi, &h->bounds_hi[k], 4);
        if (!ivm__finite_bits(lo) || !ivm__finite_bits(hi)) IVM__BVH_FAIL(IVM_ERROR_BVH_BOUNDS, 0);
    }
    if (f->bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT) return ivm__validate_bvh_flat(f, diag, run, context);
    next_root = h->top_node_count + 1;
    /* The top level, breadth-first from element 1: the k-th inner link met in element and slot order is
     * element k + 2, so every node is reached exactly once and only from an earlier one. */
    for (i = 1; i < next_node; ++i) {
        const ivm_bvh_node* n = &nodes[i];
        int s;
        const int used = ivm__bvh_scan_node(h, n, i, next_node, &levels, &level_end, &r, &where);
        if (used < 0) IVM__BVH_FAIL(r, where);
        for (s = 0; s < used; ++s) {
            const uint32_t child = n->child[s], meta = n->meta[s];
            if (meta == IVM_BVH_META_INNER) {
                if (child != next_node || child > h->top_node_count) IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, i);
                ++next_node;
                if (!ivm__bvh_contains(n, (uint32_t)s, &nodes[child])) IVM__BVH_FAIL(IVM_ERROR_BVH_BOUNDS, i);
            } else if (meta & IVM_BVH_META_CLUSTER) {
                /* Cluster references in increasing cluster order, each with the next bottom tree; a
                 * cluster left out has nothing to hit. */
                const uint32_t c = meta & IVM_BVH_META_INDEX_MASK;
                uint32_t end = 0, depth = 0, j, q;
                const ivm_bvh_node* root;
                if (c >= f->cluster_count || c < next_cluster || child != next_root || child >= count)
                    IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, i);
                for (j = next_cluster; j < c; ++j) {
                    const ivm_cluster* skipped = &f->clusters[j];
                    const uint64_t last = (uint64_t)skipped->first_triangle + skipped->triangle_count;
                    if (last > f->triangle_count || !ivm__all_degenerate(f, skipped->first_triangle, last, &where))
                        IVM__BVH_FAIL(IVM_ERROR_BVH_LEAVES, j);
                }
                next_cluster = c + 1;
                ++refs;
                r = ivm__bvh_bottom(f, child, c, &end, &depth, &max_leaf, &where);
                if (r == IVM_ERROR_INDEX_OUT_OF_RANGE)
                    return ivm__fail(diag, r, IVM_SECTION_TRIS, IVM_NO_LOCATION, where);
                if (r != IVM_OK) IVM__BVH_FAIL(r, where);
                if (depth > bottom_depth) bottom_depth = depth;
                next_root = end;
                /* The reference's mesh-frame box holds the root's local boxes moved by the origin. */
                root = &nodes[child];
                for (j = 0; j < IVM_BVH_WIDTH && root->child[j] != IVM_BVH_EMPTY; ++j)
                    for (q = 0; q < 3; ++q) {
                        const double o = f->clusters[c].origin[q];
                        if (!((double)n->bounds_lo[q][s] <= o + (double)root->bounds_lo[q][j] &&
                              (double)n->bounds_hi[q][s] >= o + (double)root->bounds_hi[q][j]))
                            IVM__BVH_FAIL(IVM_ERROR_BVH_BOUNDS, i);
                    }
            } else {
                IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, i); /* a leaf in the top level */
            }
        }
    }
    if (next_node != h->top_node_count + 1 || levels != h->top_depth || refs != h->cluster_refs ||
        next_root != count || bottom_depth != h->bottom_depth || max_leaf != h->max_leaf_triangles)
        IVM__BVH_FAIL(IVM_ERROR_BVH_STRUCTURE, 0);
    for (k = next_cluster; k < f->cluster_count; ++k) {
        const ivm_cluster* skipped = &f->clusters[k];
        const uint64_t last = (uint64_t)skipped->first_triangle + skipped->triangle_count;
        if (last > f->triangle_count || !ivm__all_degenerate(f, skipped->first_triangle, last, &where))
            IVM__BVH_FAIL(IVM_ERROR_BVH_LEAVES, k);
    }
#undef IVM__BVH_FAIL
    return IVM_OK;
}

ivm_result ivm_validate(const ivm_file* file, uint32_t checks, ivm_diagnostic* diag) {
    return ivm_validate_parallel(file, checks, diag, NULL, NULL);
}

ivm_result ivm_validate_parallel(const ivm_file* file, uint32_t checks, ivm_diagnostic* diag, ivm_run_tasks run,
                                 void* context) {
    uint32_t i;
    uint64_t bad;
    ivm_section s;
    if (diag) {
        diag->result = IVM_OK;
        diag->section_type = 0;
        diag->byte_offset = IVM_NO_LOCATION;
        diag->element = IVM_NO_LOCATION;
    }
    if (!file || !file->bytes) return ivm__fail(diag, IVM_ERROR_INVALID_ARGUMENT, 0, IVM_NO_LOCATION, IVM_NO_LOCATION);

    /* Rules 18 and 19: payload checksums, then zero padding between, before and after payloads. */
    if (checks & (IVM_CHECK_CHECKSUMS | IVM_CHECK_PADDING)) {
        uint64_t cursor = IVM_HEADER_SIZE + (uint64_t)file->section_count * IVM_SECTION_ENTRY_SIZE;
        for (i = 0; i < file->section_count; ++i) {
            ivm_section_at(file, i, &s);
            if ((checks & IVM_CHECK_CHECKSUMS) && ivm_crc32c(0, s.data, (size_t)s.size) != s.checksum)
                return ivm__fail(diag, IVM_ERROR_SECTION_CHECKSUM, s.type, s.offset, i);
            if ((checks & IVM_CHECK_PADDING) && s.size) {
                for (; cursor < s.offset; ++cursor)
                    if (file->bytes[cursor]) return ivm__fail(diag, IVM_ERROR_PADDING_NOT_ZERO, 0, cursor, IVM_NO_LOCATION);
                cursor = s.offset + s.size;
            }
        }
        if (checks & IVM_CHECK_PADDING)
            for (; cursor < file->size; ++cursor)
                if (file->bytes[cursor]) return ivm__fail(diag, IVM_ERROR_PADDING_NOT_ZERO, 0, cursor, IVM_NO_LOCATION);
    }

    /* Rule 20: the frame. */
    if (checks & IVM_CHECK_FRAME) {
        const ivm_frame* f = file->frame;
        if (!ivm__finite_double(f->translation[0]) || !ivm__finite_double(f->translation[1]) ||
            !ivm__finite_double(f->translation[2]) || f->origin_mode > IVM_ORIGIN_GLOBAL || f->reserved)
            return ivm__fail(diag, IVM_ERROR_BAD_FRAME, IVM_SECTION_ORIG, IVM_NO_LOCATION, 0);
    }

    /* Rules 21, 22 and 24: clusters tile the triangles and vertices in order, each triangle uses only
     * its cluster's vertices, and each cluster's box holds its vertices. After this no index can
     * leave its array. */
    if (checks & IVM_CHECK_CLUSTERS) {
        uint32_t next_triangle = 0, next_vertex = 0, c;
        const int global = file->frame->origin_mode == IVM_ORIGIN_GLOBAL;
        for (c = 0; c < file->cluster_count; ++c) {
            const ivm_cluster* cl = &file->clusters[c];
            uint32_t t, v, k;
            if (cl->first_triangle != next_triangle || cl->first_vertex != next_vertex ||
                cl->triangle_count > file->triangle_count - next_triangle ||
                cl->vertex_count > file->vertex_count - next_vertex)
                return ivm__fail(diag, IVM_ERROR_CLUSTER_RANGE, IVM_SECTION_CLUS, IVM_NO_LOCATION, c);
            for (k = 0; k < 3; ++k) {
                if (!ivm__finite_double(cl->origin[k]) || (global && cl->origin[k] != 0.0))
                    return ivm__fail(diag, IVM_ERROR_BAD_FRAME, IVM_SECTION_CLUS, IVM_NO_LOCATION, c);
                /* A box with an infinite side would hold any vertex and tell a tracer nothing. */
                if (cl->vertex_count && !(ivm__finite_double(cl->bounds_min[k]) && ivm__finite_double(cl->bounds_max[k]) &&
                                          cl->bounds_min[k] <= cl->bounds_max[k]))
                    return ivm__fail(diag, IVM_ERROR_CLUSTER_BOUNDS, IVM_SECTION_CLUS, IVM_NO_LOCATION, c);
            }
            for (t = cl->first_triangle; t < cl->first_triangle + cl->triangle_count; ++t)
                for (k = 0; k < 3; ++k) {
                    const uint32_t idx = file->indices[3ull * t + k];
                    if (idx < cl->first_vertex || idx - cl->first_vertex >= cl->vertex_count)
                        return ivm__fail(diag, IVM_ERROR_INDEX_OUT_OF_RANGE, IVM_SECTION_TRIS, IVM_NO_LOCATION, t);
                }
            for (v = cl->first_vertex; v < cl->first_vertex + cl->vertex_count; ++v)
                for (k = 0; k < 3; ++k) {
                    const float p = file->positions[3ull * v + k];
                    if (!(p >= cl->bounds_min[k] && p <= cl->bounds_max[k]))
                        return ivm__fail(diag, ivm__all_finite(&p, 1, &bad) ? IVM_ERROR_CLUSTER_BOUNDS : IVM_ERROR_NON_FINITE,
                                         IVM_SECTION_VPOS, IVM_NO_LOCATION, v);
                }
            next_triangle += cl->triangle_count;
            next_vertex += cl->vertex_count;
        }
        if (next_triangle != file->triangle_count || next_vertex != file->vertex_count)
            return ivm__fail(diag, IVM_ERROR_CLUSTER_RANGE, IVM_SECTION_CLUS, IVM_NO_LOCATION, file->cluster_count);
    }

    /* Rule 23: finite values. Records of degenerate triangles are zero (rule 26), so all are finite. */
    if (checks & IVM_CHECK_VALUES) {
        if (!ivm__all_finite(file->positions, 3ull * file->vertex_count, &bad))
            return ivm__fail(diag, IVM_ERROR_NON_FINITE, IVM_SECTION_VPOS, IVM_NO_LOCATION, bad / 3u);
        if (!ivm__all_finite(file->records, (uint64_t)file->record_floats * file->triangle_count, &bad))
            return ivm__fail(diag, IVM_ERROR_NON_FINITE, IVM_SECTION_IVMR, IVM_NO_LOCATION, bad / file->record_floats);
        if (file->normals && !ivm__all_finite(file->normals, 3ull * file->vertex_count, &bad))
            return ivm__fail(diag, IVM_ERROR_NON_FINITE, IVM_SECTION_VNRM, IVM_NO_LOCATION, bad / 3u);
        if (file->texcoords && !ivm__all_finite(file->texcoords, 2ull * file->vertex_count, &bad))
            return ivm__fail(diag, IVM_ERROR_NON_FINITE, IVM_SECTION_VUV0, IVM_NO_LOCATION, bad / 2u);
        if (file->error_bounds && !ivm__all_finite(file->error_bounds, file->triangle_count, &bad))
            return ivm__fail(diag, IVM_ERROR_NON_FINITE, IVM_SECTION_TERR, IVM_NO_LOCATION, bad);
    }

    /* Rules 25 and 26: flags are known, DEGENERATE is set exactly when a reason is, and a degenerate
     * triangle's record is zero so that no tracer can hit it even without reading the flags. */
    if (checks & IVM_CHECK_FLAGS) {
        for (i = 0; i < file->triangle_count; ++i) {
            const uint8_t f = file->triangle_flags[i];
            const int degenerate = (f & IVM_TRI_DEGENERATE) != 0, reason = (f & IVM_TRI_REASON_MASK) != 0;
            if ((f & ~IVM_TRI_KNOWN_MASK) || degenerate != reason)
                return ivm__fail(diag, IVM_ERROR_BAD_TRIANGLE_FLAGS, IVM_SECTION_TFLG, IVM_NO_LOCATION, i);
            if (degenerate) {
                const uint8_t* rec = (const uint8_t*)(file->records + (uint64_t)i * file->record_floats);
                uint32_t k;
                for (k = 0; k < file->record_floats * 4u; ++k)
                    if (rec[k]) return ivm__fail(diag, IVM_ERROR_DEGENERATE_RECORD, IVM_SECTION_IVMR, IVM_NO_LOCATION, i);
            }
        }
    }

    /* Rules 27 to 29: the acceleration structure, when the file has one of a known format. */
    if ((checks & IVM_CHECK_BVH) && file->bvh) {
        const ivm_result r = ivm__validate_bvh(file, diag, run, context);
        if (r != IVM_OK) return r;
    }
    return IVM_OK;
}

#endif /* IVM_LOADER_IMPLEMENTATION */
