// ivm inspect: what is in a file — version, sections, counts, bounds, the origin frame.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <vector>

#include "commands.h"
#include "diagnostics.h"
#include "dump.h"
#include "exit_codes.h"
#include "open_ivm.h"

namespace ivm {
namespace {

struct Summary {
    double world_min[3] = {INFINITY, INFINITY, INFINITY}, world_max[3] = {-INFINITY, -INFINITY, -INFINITY};
    uint64_t degenerate = 0, zero_area = 0, repeated_index = 0, non_finite = 0, unrepresentable = 0,
             ill_conditioned = 0;
    uint32_t cluster_min = 0, cluster_median = 0, cluster_max = 0;
    double origin_distance_max = 0;  // farthest cluster origin from the frame's translation
};

Summary summarize(const ivm_file& f) {
    Summary s;
    std::vector<uint32_t> sizes;
    sizes.reserve(f.cluster_count);
    for (uint32_t c = 0; c < f.cluster_count; ++c) {
        const ivm_cluster& cl = f.clusters[c];
        sizes.push_back(cl.triangle_count);
        double d2 = 0;
        for (int k = 0; k < 3; ++k) {
            d2 += cl.origin[k] * cl.origin[k];
            if (!cl.vertex_count) continue;
            const double t = f.frame->translation[k] + cl.origin[k];
            s.world_min[k] = std::min(s.world_min[k], t + cl.bounds_min[k]);
            s.world_max[k] = std::max(s.world_max[k], t + cl.bounds_max[k]);
        }
        s.origin_distance_max = std::max(s.origin_distance_max, std::sqrt(d2));
    }
    if (!sizes.empty()) {
        std::sort(sizes.begin(), sizes.end());
        s.cluster_min = sizes.front();
        s.cluster_median = sizes[sizes.size() / 2];
        s.cluster_max = sizes.back();
    }
    for (uint32_t t = 0; t < f.triangle_count; ++t) {
        const uint8_t fl = f.triangle_flags[t];
        s.degenerate += (fl & IVM_TRI_DEGENERATE) != 0;
        s.zero_area += (fl & IVM_TRI_ZERO_AREA) != 0;
        s.repeated_index += (fl & IVM_TRI_REPEATED_INDEX) != 0;
        s.non_finite += (fl & IVM_TRI_NON_FINITE) != 0;
        s.unrepresentable += (fl & IVM_TRI_UNREPRESENTABLE) != 0;
        s.ill_conditioned += (fl & IVM_TRI_ILL_CONDITIONED) != 0;
    }
    return s;
}

// A format 2 BVHN (format/SPEC.md 6.9.1) in numbers. inspect only parses, so the walk guards every
// link (a later node inside the section, at most IVM_BVH_MAX_DEPTH levels, and no more slots than a
// tree of these nodes has, which a node linked twice would exceed) and gives up on the first bad one:
// `walked` false then, and only the element-order counts are meaningful.
struct FlatBvhStats {
    uint64_t nodes = 0, leaves = 0, used_slots = 0, leaf_triangles = 0;
    uint64_t cluster_runs = 0;  // runs of leaves of one cluster along the depth-first walk
    bool walked = false;
};

FlatBvhStats flatBvhStats(const ivm_file& f) {
    FlatBvhStats st;
    const uint32_t count = f.bvh_element_count;
    st.nodes = count - 1;
    for (uint32_t i = 1; i < count; ++i) {
        const ivm_bvh_node& n = f.bvh_elements[i];
        for (uint32_t s = 0; s < IVM_BVH_WIDTH && n.child[s] != IVM_BVH_EMPTY; ++s) {
            ++st.used_slots;
            if (n.meta[s] & IVM_BVH_META_LEAF) {
                ++st.leaves;
                st.leaf_triangles += (n.meta[s] & IVM_BVH_LEAF_COUNT_MASK) + 1;
            }
        }
    }
    if (count < 2) return st;
    uint32_t path_node[IVM_BVH_MAX_DEPTH], path_slot[IVM_BVH_MAX_DEPTH];
    uint32_t depth = 0, node = 1, s = 0, last_cluster = 0;
    uint64_t slots_left = st.used_slots;
    bool any = false;
    for (;;) {
        const ivm_bvh_node& n = f.bvh_elements[node];
        if (s < IVM_BVH_WIDTH && n.child[s] != IVM_BVH_EMPTY) {
            const uint32_t child = n.child[s], meta = n.meta[s];
            ++s;
            if (slots_left-- == 0) return st;
            if (meta & IVM_BVH_META_LEAF) {
                const uint32_t c = (meta & ~IVM_BVH_META_LEAF) >> IVM_BVH_LEAF_CLUSTER_SHIFT;
                st.cluster_runs += !any || c != last_cluster;
                any = true;
                last_cluster = c;
            } else {
                if (child <= node || child >= count || depth + 1 >= IVM_BVH_MAX_DEPTH) return st;
                path_node[depth] = node;
                path_slot[depth++] = s;
                node = child;
                s = 0;
            }
        } else if (depth == 0) {
            break;
        } else {
            node = path_node[--depth];
            s = path_slot[depth];
        }
    }
    st.walked = true;
    return st;
}

const char* recordName(uint32_t format) { return format == IVM_RECORD_IVM9 ? "IVM9" : "IVM12"; }
const char* originModeName(uint32_t mode) { return mode == IVM_ORIGIN_GLOBAL ? "global" : "local"; }

nlohmann::json toJson(const std::string& path, const ivm_file& f, const Summary& s) {
    using nlohmann::json;
    json sections = json::array();
    for (uint32_t i = 0; i < f.section_count; ++i) {
        ivm_section sec;
        ivm_section_at(&f, i, &sec);
        char type[5];
        ivm_section_type_name(sec.type, type);
        sections.push_back({{"type", type},
                            {"required", (sec.flags & IVM_SECTION_FLAG_REQUIRED) != 0},
                            {"offset", sec.offset},
                            {"size", sec.size},
                            {"count", sec.count},
                            {"stride", sec.stride},
                            {"format", sec.format},
                            {"checksum", sec.checksum}});
    }
    json doc = {
        {"generator", generatorName()},
        {"schema_version", 1},
        {"file", path},
        {"size", f.size},
        {"format_version", std::to_string(f.version_major) + "." + std::to_string(f.version_minor)},
        {"record_format", recordName(f.record_format)},
        {"triangles", f.triangle_count},
        {"vertices", f.vertex_count},
        {"clusters", f.cluster_count},
        {"frame",
         {{"translation", {f.frame->translation[0], f.frame->translation[1], f.frame->translation[2]}},
          {"origin_mode", originModeName(f.frame->origin_mode)},
          {"cluster_triangles", {{"min", s.cluster_min}, {"median", s.cluster_median}, {"max", s.cluster_max}}},
          {"max_origin_offset", s.origin_distance_max}}},
        {"triangle_flags",
         {{"degenerate", s.degenerate},
          {"zero_area", s.zero_area},
          {"repeated_index", s.repeated_index},
          {"non_finite", s.non_finite},
          {"unrepresentable", s.unrepresentable},
          {"ill_conditioned", s.ill_conditioned}}},
        {"sections", sections},
    };
    if (f.vertex_count) {
        doc["bounds"] = {{"min", {s.world_min[0], s.world_min[1], s.world_min[2]}},
                         {"max", {s.world_max[0], s.world_max[1], s.world_max[2]}}};
    }
    if (f.bvh && f.bvh_format == IVM_BVH_FORMAT_WIDE8) {
        doc["bvh"] = {{"format", "wide8"},
                      {"top_nodes", f.bvh->top_node_count},
                      {"bottom_nodes", f.bvh_element_count - 1 - f.bvh->top_node_count},
                      {"cluster_refs", f.bvh->cluster_refs},
                      {"top_depth", f.bvh->top_depth},
                      {"bottom_depth", f.bvh->bottom_depth},
                      {"max_leaf_triangles", f.bvh->max_leaf_triangles},
                      {"bytes_per_triangle", f.triangle_count ? double(f.bvh_nodes_size) / f.triangle_count : 0.0}};
    } else if (f.bvh && f.bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT) {
        const FlatBvhStats b = flatBvhStats(f);
        doc["bvh"] = {{"format", "wide8_flat"},
                      {"nodes", b.nodes},
                      {"depth", f.bvh->top_depth},
                      {"leaves", b.leaves},
                      {"max_leaf_triangles", f.bvh->max_leaf_triangles},
                      {"mean_leaf_triangles", b.leaves ? double(b.leaf_triangles) / b.leaves : 0.0},
                      {"mean_used_slots", b.nodes ? double(b.used_slots) / b.nodes : 0.0},
                      {"cluster_runs", b.walked ? json(b.cluster_runs) : json(nullptr)},
                      {"bytes_per_triangle", f.triangle_count ? double(f.bvh_nodes_size) / f.triangle_count : 0.0}};
    }
    if (f.metadata) {
        json meta = json::parse(f.metadata, f.metadata + f.metadata_size, nullptr, false);
        doc["metadata"] = meta.is_discarded() ? json(std::string(f.metadata, f.metadata_size)) : meta;
    }
    return doc;
}

void printHuman(const std::string& path, const ivm_file& f, const Summary& s) {
    std::printf("%s: .ivm format %u.%u, %" PRIu64 " bytes\n", path.c_str(), f.version_major, f.version_minor, f.size);
    std::printf("  triangles   %u (%s records, %" PRIu64 " degenerate)\n", f.triangle_count, recordName(f.record_format),
                s.degenerate);
    std::printf("  vertices    %u (cluster-local)\n", f.vertex_count);
    std::printf("  clusters    %u (triangles per cluster: min %u, median %u, max %u)\n", f.cluster_count,
                s.cluster_min, s.cluster_median, s.cluster_max);
    std::printf("  frame       %s origins, translation (%.17g, %.17g, %.17g), farthest cluster origin %.6g\n",
                originModeName(f.frame->origin_mode), f.frame->translation[0], f.frame->translation[1],
                f.frame->translation[2], s.origin_distance_max);
    if (f.vertex_count)
        std::printf("  bounds      (%.9g, %.9g, %.9g) .. (%.9g, %.9g, %.9g)\n", s.world_min[0], s.world_min[1],
                    s.world_min[2], s.world_max[0], s.world_max[1], s.world_max[2]);
    if (s.degenerate)
        std::printf("  degenerate  %" PRIu64 " zero-area, %" PRIu64 " repeated-index, %" PRIu64 " non-finite, %" PRIu64
                    " unrepresentable\n",
                    s.zero_area, s.repeated_index, s.non_finite, s.unrepresentable);
    if (f.bvh && f.bvh_format == IVM_BVH_FORMAT_WIDE8)
        std::printf("  bvh         8-wide, %u top + %u bottom nodes, depth %u + %u, leaves of at most %u triangle%s, "
                    "%.1f bytes per triangle\n",
                    f.bvh->top_node_count, f.bvh_element_count - 1 - f.bvh->top_node_count, f.bvh->top_depth,
                    f.bvh->bottom_depth, f.bvh->max_leaf_triangles, f.bvh->max_leaf_triangles == 1 ? "" : "s",
                    f.triangle_count ? double(f.bvh_nodes_size) / f.triangle_count : 0.0);
    if (f.bvh && f.bvh_format == IVM_BVH_FORMAT_WIDE8_FLAT) {
        const FlatBvhStats b = flatBvhStats(f);
        std::printf("  bvh         8-wide one level (format 2), %" PRIu64 " nodes (%.2f of 8 slots used), depth %u, %" PRIu64
                    " leaves of at most %u triangle%s (mean %.2f), ",
                    b.nodes, b.nodes ? double(b.used_slots) / b.nodes : 0.0, f.bvh->top_depth, b.leaves,
                    f.bvh->max_leaf_triangles, f.bvh->max_leaf_triangles == 1 ? "" : "s",
                    b.leaves ? double(b.leaf_triangles) / b.leaves : 0.0);
        if (b.walked)
            std::printf("%" PRIu64 " cluster runs, ", b.cluster_runs);
        else
            std::printf("links not followed (run 'ivm check'), ");
        std::printf("%.1f bytes per triangle\n", f.triangle_count ? double(f.bvh_nodes_size) / f.triangle_count : 0.0);
    }
    std::printf("  sections\n    %-5s %-3s %12s %12s %10s %6s %6s %10s\n", "type", "req", "offset", "size", "count",
                "stride", "format", "crc32c");
    for (uint32_t i = 0; i < f.section_count; ++i) {
        ivm_section sec;
        ivm_section_at(&f, i, &sec);
        char type[5];
        ivm_section_type_name(sec.type, type);
        std::printf("    %-5s %-3s %12" PRIu64 " %12" PRIu64 " %10" PRIu64 " %6u %6u   %08x\n", type,
                    (sec.flags & IVM_SECTION_FLAG_REQUIRED) ? "yes" : "no", sec.offset, sec.size, sec.count,
                    sec.stride, sec.format, sec.checksum);
    }
}

}  // namespace

CLI::App* addInspectCommand(CLI::App& app, int* exit_code) {
    CLI::App* cmd = app.add_subcommand("inspect", "Show a file's version, sections, counts, bounds and origin frame.");
    cmd->footer("Example: ivm inspect bunny.ivm --json\nThe file is parsed (structure only); run 'ivm check' to validate its data.");
    auto path = std::make_shared<std::string>();
    auto json_out = std::make_shared<bool>(false);
    auto dump = std::make_shared<bool>(false);
    cmd->add_option("file", *path, "The .ivm file")->required();
    cmd->add_flag("--json", *json_out, "Print one JSON document on stdout instead of a table (default: off)");
    cmd->add_flag("--dump", *dump,
                  "Print an annotated hex dump, field by field and element by element, as in the worked\n"
                  "example of format/SPEC.md; meant for small files (default: off)")
        ->excludes("--json");
    cmd->callback([=]() {
        OpenedIvm opened;
        if (!openIvmOrReport(*path, 0, &opened)) {
            *exit_code = kExitFailed;
            return;
        }
        if (*dump) {
            const std::vector<uint8_t> bytes(opened.map.data(), opened.map.data() + opened.map.size());
            std::fputs(annotatedDump(bytes).c_str(), stdout);
            *exit_code = kExitOk;
            return;
        }
        const Summary s = summarize(opened.file);
        if (*json_out)
            std::printf("%s\n", toJson(*path, opened.file, s).dump(2).c_str());
        else
            printHuman(*path, opened.file, s);
        *exit_code = kExitOk;
    });
    return cmd;
}

}  // namespace ivm
