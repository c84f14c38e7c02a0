#include "support/simple_bvh.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "writer.h"

namespace ivm::test {
namespace {

struct Box {
    float lo[3], hi[3];
};

Box emptyBox() {
    Box b;
    for (int k = 0; k < 3; ++k) {
        b.lo[k] = std::numeric_limits<float>::infinity();
        b.hi[k] = -std::numeric_limits<float>::infinity();
    }
    return b;
}

void grow(Box* b, const Box& o) {
    for (int k = 0; k < 3; ++k) {
        b->lo[k] = std::min(b->lo[k], o.lo[k]);
        b->hi[k] = std::max(b->hi[k], o.hi[k]);
    }
}

struct Item {  // one slot's content
    Box box;
    uint32_t child, meta;
};

// Groups items eight per node, level by level, until one node is left. levels[0] is the root level.
// Links of inner slots are filled in by emit().
std::vector<std::vector<std::vector<Item>>> group(std::vector<Item> items) {
    std::vector<std::vector<std::vector<Item>>> levels;  // bottom-up first
    while (true) {
        std::vector<std::vector<Item>> nodes;
        for (size_t i = 0; i < items.size(); i += IVM_BVH_WIDTH)
            nodes.emplace_back(items.begin() + i, items.begin() + std::min(items.size(), i + IVM_BVH_WIDTH));
        levels.push_back(nodes);
        if (nodes.size() == 1) break;
        std::vector<Item> parents;
        for (const auto& n : nodes) {
            Item p{emptyBox(), 0, IVM_BVH_META_INNER};
            for (const Item& it : n) grow(&p.box, it.box);
            parents.push_back(p);
        }
        items = parents;
    }
    std::reverse(levels.begin(), levels.end());
    return levels;
}

uint32_t nodeCount(const std::vector<std::vector<std::vector<Item>>>& levels) {
    uint32_t n = 0;
    for (const auto& l : levels) n += static_cast<uint32_t>(l.size());
    return n;
}

// Writes the levels as nodes from element `base` on, breadth first: node j of level L + 1 is linked
// from the j-th inner slot of level L.
void emit(const std::vector<std::vector<std::vector<Item>>>& levels, uint32_t base, std::vector<ivm_bvh_node>* out) {
    uint32_t next = base + 1;  // the next node an inner link names
    for (const auto& level : levels)
        for (const auto& node : level) {
            ivm_bvh_node n;
            std::memset(&n, 0, sizeof n);
            for (uint32_t s = 0; s < IVM_BVH_WIDTH; ++s) {
                n.child[s] = IVM_BVH_EMPTY;
                if (s >= node.size()) continue;
                const Item& it = node[s];
                for (int k = 0; k < 3; ++k) {
                    n.bounds_lo[k][s] = it.box.lo[k];
                    n.bounds_hi[k][s] = it.box.hi[k];
                }
                n.meta[s] = it.meta;
                n.child[s] = it.meta == IVM_BVH_META_INNER ? next++ : it.child;
            }
            (*out)[base++] = n;
        }
}

// The bytes of `f` with its BVHN (if any) replaced by `elements` of `format`, parsed and validated.
std::vector<uint8_t> replaceBvh(const ivm_file& f, const std::vector<ivm_bvh_node>& elements, uint32_t format,
                                std::string* error) {
    // The file's other sections as they are, plus this one.
    std::vector<SectionPayload> sections;
    for (uint32_t i = 0; i < f.section_count; ++i) {
        ivm_section s;
        if (ivm_section_at(&f, i, &s) != IVM_OK) {
            if (error) *error = "cannot read section " + std::to_string(i);
            return {};
        }
        if (s.type == IVM_SECTION_BVHN) continue;
        sections.push_back({s.type, s.flags, s.stride, s.format, s.count, s.data, s.size});
    }
    sections.push_back({IVM_SECTION_BVHN, 0, IVM_BVH_STRIDE, format, elements.size(), elements.data(),
                        elements.size() * sizeof(ivm_bvh_node)});
    std::vector<uint8_t> bytes = layoutIvm(sections);
    ivm_file parsed;
    ivm_diagnostic diag;
    if (ivm_parse(bytes.data(), bytes.size(), &parsed, &diag) != IVM_OK ||
        ivm_validate(&parsed, IVM_CHECK_ALL, &diag) != IVM_OK) {
        if (error)
            *error = std::string("the simple BVHN is invalid: ") + ivm_result_name(diag.result) + " at element " +
                     std::to_string(diag.element);
        return {};
    }
    return bytes;
}

bool traceable(const ivm_file& f, const ivm_cluster& cl) {
    for (uint32_t t = cl.first_triangle; t < cl.first_triangle + cl.triangle_count; ++t)
        if (!(f.triangle_flags[t] & IVM_TRI_DEGENERATE)) return true;
    return false;
}

}  // namespace

std::vector<uint8_t> withSimpleBvh(const ivm_file& f, uint32_t leaf_size, std::string* error) {
    leaf_size = std::max(1u, std::min(leaf_size, IVM_BVH_MAX_LEAF_TRIANGLES));
    // Bottom trees, one per cluster with triangles.
    struct Tree {
        uint32_t cluster;
        std::vector<std::vector<std::vector<Item>>> levels;
    };
    std::vector<Tree> trees;
    uint32_t max_leaf = 0, bottom_depth = 0;
    for (uint32_t c = 0; c < f.cluster_count; ++c) {
        const ivm_cluster& cl = f.clusters[c];
        // A cluster of degenerate triangles alone needs no reference (and gets none: an all-degenerate
        // file has an empty top level).
        if (!traceable(f, cl)) continue;
        std::vector<Item> leaves;
        for (uint32_t first = cl.first_triangle; first < cl.first_triangle + cl.triangle_count; first += leaf_size) {
            const uint32_t n = std::min(leaf_size, cl.first_triangle + cl.triangle_count - first);
            Item leaf{emptyBox(), first, n};
            for (uint32_t t = first; t < first + n; ++t)
                for (int j = 0; j < 3; ++j) {
                    const float* p = f.positions + 3ull * f.indices[3ull * t + j];
                    Box v;
                    for (int k = 0; k < 3; ++k) v.lo[k] = v.hi[k] = p[k];
                    grow(&leaf.box, v);
                }
            leaves.push_back(leaf);
            max_leaf = std::max(max_leaf, n);
        }
        trees.push_back({c, group(leaves)});
        bottom_depth = std::max(bottom_depth, static_cast<uint32_t>(trees.back().levels.size()));
    }

    std::vector<ivm_bvh_node> elements(1);
    ivm_bvh_header header;
    std::memset(&header, 0, sizeof header);
    header.width = IVM_BVH_WIDTH;
    if (!trees.empty()) {
        // Cluster references: the bottom root's slot boxes moved by the origin in float64, rounded out.
        std::vector<Item> refs;
        for (const Tree& t : trees) {
            const auto& root = t.levels[0][0];
            const double* origin = f.clusters[t.cluster].origin;
            Item ref{emptyBox(), 0, IVM_BVH_META_CLUSTER | t.cluster};
            for (int k = 0; k < 3; ++k) {
                double lo = INFINITY, hi = -INFINITY;
                for (const Item& it : root) {
                    lo = std::min(lo, origin[k] + double(it.box.lo[k]));
                    hi = std::max(hi, origin[k] + double(it.box.hi[k]));
                }
                float l = static_cast<float>(lo), h = static_cast<float>(hi);
                if (double(l) > lo) l = std::nextafter(l, -INFINITY);
                if (double(h) < hi) h = std::nextafter(h, INFINITY);
                ref.box.lo[k] = l;
                ref.box.hi[k] = h;
            }
            refs.push_back(ref);
        }
        const auto top = group(refs);
        const uint32_t top_count = nodeCount(top);
        // Bottom trees follow the top level in the order of their references.
        uint32_t base = 1 + top_count;
        size_t r = 0;
        for (const Tree& t : trees) {
            refs[r++].child = base;
            base += nodeCount(t.levels);
        }
        elements.resize(base);
        // The references sit in the last top level, in order; give them their roots.
        auto top_linked = top;
        size_t next_ref = 0;
        for (auto& node : top_linked.back())
            for (Item& it : node) it.child = refs[next_ref++].child;
        emit(top_linked, 1, &elements);
        for (size_t i = 0; i < trees.size(); ++i) emit(trees[i].levels, refs[i].child, &elements);
        header.top_node_count = top_count;
        header.cluster_refs = static_cast<uint32_t>(trees.size());
        header.max_leaf_triangles = max_leaf;
        header.top_depth = static_cast<uint32_t>(top.size());
        header.bottom_depth = bottom_depth;
        Box all = emptyBox();
        for (const Item& it : top[0][0]) grow(&all, it.box);
        for (int k = 0; k < 3; ++k) {
            header.bounds_lo[k] = all.lo[k];
            header.bounds_hi[k] = all.hi[k];
        }
    }
    static_assert(sizeof(ivm_bvh_header) == sizeof(ivm_bvh_node), "BVHN elements are all 256 bytes");
    std::memcpy(&elements[0], &header, sizeof header);

    return replaceBvh(f, elements, IVM_BVH_FORMAT_WIDE8, error);
}

std::vector<uint8_t> withSimpleFlatBvh(const ivm_file& f, uint32_t leaf_size, std::string* error) {
    leaf_size = std::max(1u, std::min(leaf_size, IVM_BVH_MAX_LEAF_TRIANGLES));
    // The tree as nodes of items; an inner item names the node it links to by its index in `nodes`.
    struct Node {
        std::vector<Item> slots;
        std::vector<size_t> kids;  // per slot: the node of an inner slot, unused for a leaf
    };
    std::vector<Node> nodes;
    struct Ref {
        Item item;
        size_t node;  // for an inner item
    };
    // Groups refs eight per node until at most `until` are left; returns what is left.
    auto groupUp = [&nodes](std::vector<Ref> refs, size_t until) {
        while (refs.size() > until) {
            std::vector<Ref> parents;
            for (size_t i = 0; i < refs.size(); i += IVM_BVH_WIDTH) {
                Node n;
                Ref p{{emptyBox(), 0, IVM_BVH_META_INNER}, nodes.size()};
                for (size_t j = i; j < std::min(refs.size(), i + IVM_BVH_WIDTH); ++j) {
                    n.slots.push_back(refs[j].item);
                    n.kids.push_back(refs[j].node);
                    grow(&p.item.box, refs[j].item.box);
                }
                nodes.push_back(n);
                parents.push_back(p);
            }
            refs = parents;
        }
        return refs;
    };
    uint32_t max_leaf = 0;
    std::vector<Ref> clusters;  // one item per traceable cluster: its lone leaf or its subtree
    for (uint32_t c = 0; c < f.cluster_count; ++c) {
        const ivm_cluster& cl = f.clusters[c];
        if (!traceable(f, cl)) continue;
        std::vector<Ref> leaves;
        for (uint32_t first = cl.first_triangle; first < cl.first_triangle + cl.triangle_count; first += leaf_size) {
            const uint32_t n = std::min(leaf_size, cl.first_triangle + cl.triangle_count - first);
            Ref leaf{{emptyBox(), first, IVM_BVH_META_LEAF | (c << IVM_BVH_LEAF_CLUSTER_SHIFT) | (n - 1)}, 0};
            for (int k = 0; k < 3; ++k) {
                double lo = INFINITY, hi = -INFINITY;
                for (uint32_t t = first; t < first + n; ++t) {
                    if (f.triangle_flags[t] & IVM_TRI_DEGENERATE) continue;  // never boxed
                    for (int j = 0; j < 3; ++j) {
                        const double p = cl.origin[k] + double(f.positions[3ull * f.indices[3ull * t + j] + k]);
                        lo = std::min(lo, p);
                        hi = std::max(hi, p);
                    }
                }
                if (lo > hi) lo = hi = cl.origin[k];  // a leaf of degenerate triangles only: any box holds them
                float l = static_cast<float>(lo), h = static_cast<float>(hi);
                if (double(l) > lo) l = std::nextafter(l, -INFINITY);
                if (double(h) < hi) h = std::nextafter(h, INFINITY);
                leaf.item.box.lo[k] = l;
                leaf.item.box.hi[k] = h;
            }
            leaves.push_back(leaf);
            max_leaf = std::max(max_leaf, n);
        }
        clusters.push_back(groupUp(leaves, 1)[0]);
    }

    std::vector<ivm_bvh_node> elements(1);
    ivm_bvh_header header;
    std::memset(&header, 0, sizeof header);
    header.width = IVM_BVH_WIDTH;
    if (!clusters.empty()) {
        std::vector<Ref> top = groupUp(clusters, 1);
        if (top[0].item.meta != IVM_BVH_META_INNER) {  // a lone leaf still needs a root node
            nodes.push_back(Node{{top[0].item}, {0}});
            top[0] = Ref{{top[0].item.box, 0, IVM_BVH_META_INNER}, nodes.size() - 1};
        }
        // Breadth-first from the root: the j-th inner link met is element j + 2.
        std::vector<size_t> order{top[0].node};
        std::vector<uint32_t> level{1};
        for (size_t i = 0; i < order.size(); ++i) {
            const Node& n = nodes[order[i]];
            ivm_bvh_node out;
            std::memset(&out, 0, sizeof out);
            for (uint32_t s = 0; s < IVM_BVH_WIDTH; ++s) {
                out.child[s] = IVM_BVH_EMPTY;
                if (s >= n.slots.size()) continue;
                const Item& it = n.slots[s];
                for (int k = 0; k < 3; ++k) {
                    out.bounds_lo[k][s] = it.box.lo[k];
                    out.bounds_hi[k][s] = it.box.hi[k];
                }
                out.meta[s] = it.meta;
                out.child[s] = it.child;
                if (it.meta == IVM_BVH_META_INNER) {
                    out.child[s] = static_cast<uint32_t>(order.size() + 1);
                    order.push_back(n.kids[s]);
                    level.push_back(level[i] + 1);
                }
            }
            elements.push_back(out);
        }
        header.top_node_count = static_cast<uint32_t>(order.size());
        header.max_leaf_triangles = max_leaf;
        header.top_depth = level.back();
        for (int k = 0; k < 3; ++k) {
            header.bounds_lo[k] = top[0].item.box.lo[k];
            header.bounds_hi[k] = top[0].item.box.hi[k];
        }
    }
    std::memcpy(&elements[0], &header, sizeof header);
    return replaceBvh(f, elements, IVM_BVH_FORMAT_WIDE8_FLAT, error);
}

}  // namespace ivm::test
