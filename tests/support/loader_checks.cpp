#include "support/loader_checks.h"

#include <stdexcept>

#include "stages/stages.h"
#include "support/example_file.h"
#include "support/simple_bvh.h"
#include "writer.h"

namespace ivm::test {

std::vector<uint8_t> exampleBytes() {
    std::string error;
    std::vector<uint8_t> b = serializeIvm(makeExampleMesh(), &error);
    if (b.empty()) throw std::runtime_error(error);
    return b;
}

std::vector<uint8_t> fullExampleBytes() {
    PreparedMesh m = makeExampleMesh();
    m.normals = {1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 0, 0, 0.5f, 0.5f, 0, 0, 0, -1};
    m.texcoords = {0, 0, 1, 0, 0, 1, 0.25f, 0.25f, 0.75f, 0.25f, 0.75f, 0.75f};
    m.error_bounds = {0, 0, 1e-7f};
    // BVHN format 1, as the worked example (the example's triangles are already in leaf order);
    // flatExampleBytes() is the format 2 one.
    ConvertSettings settings;
    settings.bvh_format = IVM_BVH_FORMAT_WIDE8;
    buildStoredBvh(settings, &m);
    std::string error;
    std::vector<uint8_t> b = serializeIvm(m, &error);
    if (b.empty()) throw std::runtime_error(error);
    return b;
}

std::vector<uint8_t> flatExampleBytes() {
    const std::vector<uint8_t> full = fullExampleBytes();
    const ExactBuffer buf(full);
    ivm_file f;
    if (ivm_parse(buf.data(), buf.size(), &f, nullptr) != IVM_OK) throw std::runtime_error("the full example does not parse");
    std::string error;
    std::vector<uint8_t> b = withSimpleFlatBvh(f, 1, &error);
    if (b.empty()) throw std::runtime_error(error);
    return b;
}

namespace {

bool inside(const void* p, uint64_t bytes, const uint8_t* data, size_t size) {
    const uint8_t* q = static_cast<const uint8_t*>(p);
    return q >= data && q <= data + size && bytes <= static_cast<uint64_t>(data + size - q);
}

}  // namespace

std::string viewsInsideBuffer(const ivm_file& f, const uint8_t* data, size_t size) {
    if (f.bytes != data || f.size != size) return "bytes/size are not the buffer's";
    const uint64_t t = f.triangle_count, v = f.vertex_count;
    if (f.record_floats != (f.record_format == IVM_RECORD_IVM9 ? 9u : 12u) ||
        (f.record_format != IVM_RECORD_IVM9 && f.record_format != IVM_RECORD_IVM12))
        return "record format";
    struct View {
        const char* name;
        const void* p;
        uint64_t bytes;
        bool required;
    } views[] = {
        {"indices", f.indices, 12 * t, t > 0},
        {"records", f.records, 4ull * f.record_floats * t, t > 0},
        {"positions", f.positions, 12 * v, v > 0},
        {"clusters", f.clusters, 64ull * f.cluster_count, f.cluster_count > 0},
        {"frame", f.frame, 32, true},
        {"triangle_flags", f.triangle_flags, t, t > 0},
        {"source_triangles", f.source_triangles, 4 * t, t > 0},
        {"source_vertices", f.source_vertices, 4 * v, false},
        {"normals", f.normals, 12 * v, false},
        {"texcoords", f.texcoords, 8 * v, false},
        {"error_bounds", f.error_bounds, 4 * t, false},
        {"bvh_nodes", f.bvh_nodes, f.bvh_nodes_size, false},
        {"metadata", f.metadata, f.metadata_size, false},
    };
    for (const View& w : views) {
        if (!w.p) {
            if (w.required) return std::string(w.name) + " missing";
            continue;
        }
        if (!inside(w.p, w.bytes, data, size)) return std::string(w.name) + " outside the buffer";
        if ((reinterpret_cast<uintptr_t>(w.p) - reinterpret_cast<uintptr_t>(data)) % IVM_PAYLOAD_ALIGNMENT)
            return std::string(w.name) + " not at a multiple of 64";
    }
    if (f.section_count > IVM_MAX_SECTIONS) return "section_count";
    for (uint32_t i = 0; i < f.section_count; ++i) {
        ivm_section s;
        if (ivm_section_at(&f, i, &s) != IVM_OK) return "ivm_section_at failed";
        if (s.size && !inside(s.data, s.size, data, size)) return "section " + std::to_string(i) + " outside the buffer";
        if (!s.size && s.data) return "empty section with data";
    }
    return {};
}

std::string traceable(const ivm_file& f) {
    uint64_t next_t = 0, next_v = 0;
    for (uint32_t c = 0; c < f.cluster_count; ++c) {
        const ivm_cluster& cl = f.clusters[c];
        if (cl.first_triangle != next_t || cl.first_vertex != next_v) return "cluster " + std::to_string(c) + " not contiguous";
        next_t += cl.triangle_count;
        next_v += cl.vertex_count;
        if (next_t > f.triangle_count || next_v > f.vertex_count) return "cluster " + std::to_string(c) + " past the end";
        for (uint64_t t = cl.first_triangle; t < next_t; ++t)
            for (int k = 0; k < 3; ++k) {
                const uint32_t i = f.indices[3 * t + k];
                if (i < cl.first_vertex || i >= next_v) return "triangle " + std::to_string(t) + " leaves its cluster";
            }
    }
    if (next_t != f.triangle_count || next_v != f.vertex_count) return "clusters do not cover the mesh";
    for (uint64_t t = 0; t < f.triangle_count; ++t) {
        const uint8_t fl = f.triangle_flags[t];
        if ((fl & ~IVM_TRI_KNOWN_MASK) || ((fl & IVM_TRI_DEGENERATE) != 0) != ((fl & IVM_TRI_REASON_MASK) != 0))
            return "flags of triangle " + std::to_string(t);
        if (fl & IVM_TRI_DEGENERATE)
            for (uint32_t k = 0; k < f.record_floats; ++k) {
                uint32_t bits;
                std::memcpy(&bits, &f.records[t * f.record_floats + k], 4);
                if (bits) return "degenerate record " + std::to_string(t) + " not zero";
            }
    }
    if (f.frame->origin_mode > IVM_ORIGIN_GLOBAL) return "origin mode";
    if (f.bvh && f.bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT) {
        // Format 2: every link names a later node, each node is linked once, every leaf lies in its
        // cluster, so a tracer can follow the tree without further checks.
        std::vector<int> linked(f.bvh_element_count, 0);
        for (uint32_t i = 1; i < f.bvh_element_count; ++i) {
            const ivm_bvh_node& n = f.bvh_elements[i];
            for (uint32_t s = 0; s < IVM_BVH_WIDTH && n.child[s] != IVM_BVH_EMPTY; ++s) {
                if (n.meta[s] == IVM_BVH_META_INNER) {
                    if (n.child[s] <= i || n.child[s] >= f.bvh_element_count || linked[n.child[s]]++)
                        return "BVHN node " + std::to_string(i) + " slot " + std::to_string(s) + " links badly";
                    continue;
                }
                const uint32_t c = (n.meta[s] & ~IVM_BVH_META_LEAF) >> IVM_BVH_LEAF_CLUSTER_SHIFT;
                const uint64_t first = n.child[s], end = first + (n.meta[s] & IVM_BVH_LEAF_COUNT_MASK) + 1;
                if (!(n.meta[s] & IVM_BVH_META_LEAF) || c >= f.cluster_count || first < f.clusters[c].first_triangle ||
                    end > uint64_t{f.clusters[c].first_triangle} + f.clusters[c].triangle_count)
                    return "BVHN node " + std::to_string(i) + " slot " + std::to_string(s) + " is a bad leaf";
            }
        }
        for (uint32_t i = 2; i < f.bvh_element_count; ++i)
            if (!linked[i]) return "BVHN node " + std::to_string(i) + " is not linked";
    }
    return {};
}

ivm_result parseAndValidate(const std::vector<uint8_t>& bytes, std::string* problem) {
    ExactBuffer buf(bytes);
    ivm_file file;
    ivm_diagnostic diag;
    ivm_result r = ivm_parse(buf.data(), buf.size(), &file, &diag);
    if (diag.result != r) *problem = "diagnostic result differs from the returned result";
    if (r != IVM_OK) {
        static const ivm_file zero{};
        if (std::memcmp(&file, &zero, sizeof file) != 0) *problem = "failed parse left *file non-zero";
        return r;
    }
    std::string views = viewsInsideBuffer(file, buf.data(), buf.size());
    if (!views.empty()) {
        *problem = "parse: " + views;
        return r;
    }
    r = ivm_validate(&file, IVM_CHECK_ALL, &diag);
    if (diag.result != r) *problem = "validate: diagnostic result differs from the returned result";
    if (r == IVM_OK) {
        const std::string t = traceable(file);
        if (!t.empty()) *problem = "validate: " + t;
    }
    return r;
}

}  // namespace ivm::test
