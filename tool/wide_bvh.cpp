#include "wide_bvh.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/task_arena.h>

#include "bvh.h"
#include "large_buffer.h"
#include "parallel_scan.h"

namespace ivm {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

double halfArea(const Box& b) {
    const double x = double(b.hi[0]) - b.lo[0], y = double(b.hi[1]) - b.lo[1], z = double(b.hi[2]) - b.lo[2];
    return x * y + y * z + z * x;
}

// One slot of a wide node before its links are final.
struct Slot {
    Box box;
    enum Kind { kInner, kLeaf } kind = kInner;
    uint32_t link = 0;   // kInner: local wide node index; kLeaf: first position in leaf order
    uint32_t count = 0;  // kLeaf: primitives
};

struct WideNode {
    Slot slots[IVM_BVH_WIDTH];
    uint32_t used = 0;
};

// A wide tree with local links: node 0 is the root, nodes in breadth-first order; leaves cover
// positions 0 .. n-1 of `order` (primitive indices of the binary build's input) in scan order.
struct WideTree {
    std::vector<WideNode> nodes;
    std::vector<uint32_t> order;
    uint32_t depth = 0;
    uint32_t max_leaf = 0;
    Box root_box;
};

// The slots of format 1's wide node over binary node b (format/SPEC.md 6.9): b's two children,
// then, while there is room, the inner child with the largest surface (the first such one on ties)
// opened. The opened child's two children take its place, so the slots keep the binary tree's
// left-to-right order. Depends on b's subtree only. Returns the slots used; only a root can be a
// leaf (a node with one leaf slot). (Format 2's collapse is planned by cost: planNode below.)
uint32_t chooseSlots(const BvhBuild& bin, uint32_t b, uint32_t kids[IVM_BVH_WIDTH]) {
    uint32_t n = 0;
    if (bin.nodes[b].isLeaf()) {
        kids[n++] = b;
        return n;
    }
    kids[n++] = b + 1;
    kids[n++] = bin.nodes[b].first_or_second;
    while (n < IVM_BVH_WIDTH) {
        int best = -1;
        double best_area = -1;
        for (uint32_t i = 0; i < n; ++i) {
            if (bin.nodes[kids[i]].isLeaf()) continue;
            const double area = halfArea(bin.nodes[kids[i]].box);
            if (area > best_area) {
                best_area = area;
                best = static_cast<int>(i);
            }
        }
        if (best < 0) break;
        const uint32_t opened = kids[best];
        for (uint32_t i = n; i > static_cast<uint32_t>(best) + 1; --i) kids[i] = kids[i - 1];
        kids[best] = opened + 1;
        kids[best + 1] = bin.nodes[opened].first_or_second;
        ++n;
    }
    return n;
}

// Format 1's collapse of a binary tree (chooseSlots), one wide node after another
// in breadth-first order; a leaf's primitives are appended to `order` as the scan meets the leaf.
WideTree collapse(const BvhBuild& bin) {
    WideTree w;
    if (bin.nodes.empty()) return w;
    w.order.reserve(bin.order.size());
    // At most one wide node per inner binary node ((nodes - 1) / 2 of them), and at least one node.
    const size_t most_nodes = std::max<size_t>(1, bin.nodes.size() / 2);
    w.nodes.reserve(most_nodes);
    std::vector<uint32_t> queue, level;  // binary node of each wide node, its level
    queue.reserve(most_nodes);
    level.reserve(most_nodes);
    queue.push_back(0);
    level.push_back(1);
    for (size_t qi = 0; qi < queue.size(); ++qi) {
        uint32_t kids[IVM_BVH_WIDTH];
        const uint32_t n = chooseSlots(bin, queue[qi], kids);
        WideNode node;
        node.used = n;
        for (uint32_t i = 0; i < n; ++i) {
            const BvhNode& k = bin.nodes[kids[i]];
            Slot& s = node.slots[i];
            s.box = k.box;
            if (k.isLeaf()) {
                s.kind = Slot::kLeaf;
                s.count = k.count;
                s.link = static_cast<uint32_t>(w.order.size());
                w.order.insert(w.order.end(), bin.order.begin() + k.first_or_second,
                               bin.order.begin() + k.first_or_second + k.count);
                w.max_leaf = std::max(w.max_leaf, k.count);
            } else {
                s.kind = Slot::kInner;
                s.link = static_cast<uint32_t>(queue.size());
                queue.push_back(kids[i]);
                level.push_back(level[qi] + 1);
            }
        }
        w.depth = std::max(w.depth, level[qi]);
        w.nodes.push_back(node);
    }
    w.root_box = bin.nodes[0].box;
    return w;
}

// Format 2's collapse, planned by cost (the dynamic programme of Ylitie, Karras and Laine, "Efficient
// incoherent ray traversal on GPUs through compressed wide BVHs", 2017, on this tree's terms). Every
// collapse of a binary tree keeps each binary leaf as exactly one slot, so collapses differ only in
// which inner binary nodes become wide nodes, and the SAH's expected cost of a ray is, up to terms
// common to all of them, the sum of those nodes' surfaces (a ray reaches a node with a chance in
// proportion to its box's surface, and each node reached costs one visit). For every binary node n
// and k = 1 .. 8, cost(n, k) is the least such sum over n's subtree when n's subtree is cut into k
// slots of one wide node: a leaf is one slot at no cost; an inner n as one slot is a wide node of
// its own, surface(n) + the least cost(n, k) for k = 2 .. 8; a cut of an inner n into k >= 2 slots
// gives a of them to its first child and k - a to its second. The greedy rule it replaces (open the
// child whose whole subtree fits, else the largest) left the nodes near the clusters half empty and
// the big overlapping boxes of a CAD mesh unopened: with the plan an incoherent ray visits 7.0 nodes
// instead of 7.6 on 2CylinderEngine and 4.55 instead of 4.63 on the bunny, and the trees have fewer
// nodes (docs/BENCHMARKS.md, "Tracer vs Embree"). Costs are float sums computed in one fixed order
// and ties go to the smaller a and k, so the plan is the same for any thread count.
// The plan's arrays are not zero-filled: planNode writes every entry that is read later (a leaf's
// cost row; an inner node's cost row, first_slots for k >= 2 and width).
struct CollapsePlan {
    float* cost = nullptr;           // [8n + k - 1]: cost(n, k), +inf where n has fewer than k leaves
    uint8_t* first_slots = nullptr;  // [8n + k - 1], k >= 2: the a of the best cut of n into k slots
    uint8_t* width = nullptr;        // by inner binary node: the slots of its wide node (2 .. 8)

    void allocate(size_t nodes) {
        storage.reserve(nodes * (8 * sizeof(float) + 8 + 1));
        cost = reinterpret_cast<float*>(storage.data());
        first_slots = storage.data() + nodes * 8 * sizeof(float);
        width = first_slots + nodes * 8;
    }

private:
    UninitBuffer storage;
};

// Plans binary node n of `nodes`, whose children are planned already (they follow it in
// depth-first order).
void planNode(const BvhNode* nodes, size_t n, CollapsePlan* plan) {
    const BvhNode& node = nodes[n];
    float* const c = &plan->cost[8 * n];
    if (node.isLeaf()) {
        c[0] = 0;
        for (int k = 1; k < 8; ++k) c[k] = kInf;
        return;
    }
    const float* const l = &plan->cost[8 * (n + 1)];
    const float* const r = &plan->cost[8 * size_t{node.first_or_second}];
    float best = kInf;
    uint8_t best_k = 2;
    for (int k = 2; k <= 8; ++k) {
        float least = kInf;
        uint8_t at = 1;
        for (int a = 1; a < k; ++a) {
            const float sum = l[a - 1] + r[k - a - 1];
            if (sum < least) {
                least = sum;
                at = static_cast<uint8_t>(a);
            }
        }
        c[k - 1] = least;
        plan->first_slots[8 * n + k - 1] = at;
        if (least < best) {
            best = least;
            best_k = static_cast<uint8_t>(k);
        }
    }
    plan->width[n] = best_k;
    c[0] = static_cast<float>(halfArea(node.box)) + best;
}

// The slots of binary node n cut into k, left to right, appended at kids[*used].
void cutSlots(const BvhNode* nodes, const CollapsePlan& plan, uint32_t n, uint32_t k, uint32_t* kids, uint32_t* used) {
    if (k == 1) {
        kids[(*used)++] = n;
        return;
    }
    const uint32_t a = plan.first_slots[8 * size_t{n} + k - 1];
    cutSlots(nodes, plan, n + 1, a, kids, used);
    cutSlots(nodes, plan, nodes[n].first_or_second, k - a, kids, used);
}

// Calls visit(b) for every node b of the subtree [begin, end) of a depth-first binary tree (begin's
// subtree), each node after its children: a small subtree on this thread from the back of its
// range (reverse depth-first order has every node's descendants before it), a large one's two
// halves in parallel and then its root.
template <typename Visit>
void childrenFirst(const BvhNode* nodes, uint32_t begin, uint32_t end, const Visit& visit) {
    constexpr uint32_t kSerialNodes = 1024;
    if (end - begin <= kSerialNodes || nodes[begin].isLeaf()) {
        for (uint32_t b = end; b-- > begin;) visit(b);
        return;
    }
    const uint32_t second = nodes[begin].first_or_second;
    tbb::parallel_invoke([&] { childrenFirst(nodes, begin + 1, second, visit); },
                         [&] { childrenFirst(nodes, second, end, visit); });
    visit(begin);
}

// One wide node of format 2's collapse: its slots' binary nodes, and the breadth-first index of
// the wide node of its first inner slot (the others follow it: a breadth-first scan numbers a
// node's inner children consecutively).
struct WideChoice {
    uint32_t kids[IVM_BVH_WIDTH];
    uint32_t used = 0;
    uint32_t inner = 0;        // inner slots
    uint32_t first_child = 0;  // wide index of the first inner slot's node
};

// Format 2's collapse (as `plan` cuts each wide node) of the joined tree, one level at a time: a
// breadth-first scan meets the wide nodes level by level, each level's in the order of their
// parents and slots, so the nodes of a level are chosen in parallel, the next level's numbered by a
// prefix sum over the inner slots, and the result is the serial scan's, node for node. Returns the
// choices in breadth-first order and the number of levels.
std::vector<WideChoice> collapseByLevel(const BvhNode* nodes, size_t node_count, const CollapsePlan& plan,
                                        uint32_t* depth, tbb::task_arena& arena) {
    std::vector<WideChoice> wide;
    *depth = 0;
    if (!node_count) return wide;
    wide.reserve(std::max<size_t>(1, node_count / 2));  // at most one per inner binary node
    std::vector<uint32_t> frontier{0}, next;  // binary nodes of this level's wide nodes
    constexpr size_t kGrain = 1024;
    while (!frontier.empty()) {
        ++*depth;
        const size_t begin = wide.size(), m = frontier.size();
        wide.resize(begin + m);
        arena.execute([&] {
            tbb::parallel_for(tbb::blocked_range<size_t>(0, m, kGrain), [&](const tbb::blocked_range<size_t>& r) {
                for (size_t i = r.begin(); i != r.end(); ++i) {
                    WideChoice& c = wide[begin + i];
                    const uint32_t b = frontier[i];
                    c.used = 0;
                    if (nodes[b].isLeaf())
                        c.kids[c.used++] = b;  // a root that is a leaf: a node of one leaf slot
                    else
                        cutSlots(nodes, plan, b, plan.width[b], c.kids, &c.used);
                    for (uint32_t s = 0; s < c.used; ++s) c.inner += !nodes[c.kids[s]].isLeaf();
                }
            });
        });
        uint64_t cursor = begin + m;  // the next level starts after this one
        for (size_t i = 0; i < m; ++i) {
            wide[begin + i].first_child = static_cast<uint32_t>(cursor);
            cursor += wide[begin + i].inner;
        }
        next.resize(cursor - (begin + m));
        arena.execute([&] {
            tbb::parallel_for(tbb::blocked_range<size_t>(0, m, kGrain), [&](const tbb::blocked_range<size_t>& r) {
                for (size_t i = r.begin(); i != r.end(); ++i) {
                    const WideChoice& c = wide[begin + i];
                    uint32_t at = c.first_child - static_cast<uint32_t>(begin + m);
                    for (uint32_t s = 0; s < c.used; ++s)
                        if (!nodes[c.kids[s]].isLeaf()) next[at++] = c.kids[s];
                }
            });
        });
        frontier.swap(next);
    }
    return wide;
}

Box triangleBox(const BvhInput& in, uint32_t t) {
    Box b;
    for (int k = 0; k < 3; ++k) {
        b.lo[k] = kInf;
        b.hi[k] = -kInf;
    }
    for (int j = 0; j < 3; ++j) {
        const float* p = in.positions + 3ull * in.indices[3ull * t + j];
        for (int k = 0; k < 3; ++k) {
            b.lo[k] = std::min(b.lo[k], p[k]);
            b.hi[k] = std::max(b.hi[k], p[k]);
        }
    }
    return b;
}

// std::nextafter(f, -inf) and std::nextafter(f, +inf) for a non-NaN f, inline: one step of the
// bit pattern (the float order is the order of the magnitude bits, sign apart), and from either
// zero to the smallest denormal of the direction; inf steps down to FLT_MAX, FLT_MAX up to inf, and
// an infinity in its own direction stays, as nextafter does (checked against it on 2e7 random
// floats and the edge values). The libm call was 4 % of the BVH stage's instructions (2.6 M calls
// on the dragon).
float nextDown(float f) {
    if (f == 0) return -std::numeric_limits<float>::denorm_min();
    if (f == -kInf) return f;
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    bits = f > 0 ? bits - 1 : bits + 1;
    std::memcpy(&f, &bits, 4);
    return f;
}
float nextUp(float f) { return -nextDown(-f); }

// Rounds a float64 coordinate to float32 towards -inf (lo) or +inf (hi), plus one more ulp so that
// a float64 sum that produced it may itself have been rounded.
float roundDown(double v) { return nextDown(static_cast<float>(v)); }
float roundUp(double v) { return nextUp(static_cast<float>(v)); }

// The float32 nearest below (floorFloat) or above (ceilFloat) a float64: the IEEE directed roundings,
// that is the nearest float f, stepped to nextDown(f) / nextUp(f) when it lies on the wrong side of
// v. Without branches: whether f steps is as good as random (six times per triangle of format 2's
// leaf boxes), and the mispredicted branches of `double(f) > v ? nextDown(f) : f` were the largest
// part of the box's cost. In bits, +1 moves away from zero and -1 towards it, so down is -1 for
// f >= +0 and +1 for f <= -0 (the sign bit), up the opposite; a step is taken only from the side
// where it is nextDown's / nextUp's (+0 never steps down: f = +0 only when v >= 0; -0 never steps
// up; +-inf step to +-FLT_MAX only from the far side; NaN never steps). The same technique and
// cases as tracer/trace_data.h's roundDown / roundUp, which Tracer.RoundUpAndDownAreDirectedRoundings
// checks against std::nextafter; here the bench hash and the `cmp` of converted files are the check.
float floorFloat(double v) {
    const float f = static_cast<float>(v);
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    const uint32_t away = 1u | static_cast<uint32_t>(static_cast<int32_t>(bits) >> 31);  // +1 or -1
    const uint32_t step = 0u - static_cast<uint32_t>(double(f) > v);                    // all ones or 0
    bits -= away & step;
    float r;
    std::memcpy(&r, &bits, 4);
    return r;
}
float ceilFloat(double v) {
    const float f = static_cast<float>(v);
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    const uint32_t away = 1u | static_cast<uint32_t>(static_cast<int32_t>(bits) >> 31);
    const uint32_t step = 0u - static_cast<uint32_t>(double(f) < v);
    bits += away & step;
    float r;
    std::memcpy(&r, &bits, 4);
    return r;
}

// A triangle's box in the mesh frame (format 2's leaf boxes): per axis origin + VPOS in float64
// (SPEC 6.9.1), rounded outward to float32. The float64 sum rounds monotonically, so the least of
// the three sums is the sum of the least float coordinate (and the same for the greatest): one
// addition per bound instead of one per corner. Exact also at the edges: the float minimum skips a
// NaN as the float64 one did (both start from an infinity and keep it on a NaN); a zero origin
// (where -0 and +0 would give sums of different sign that compare equal) and a non-finite one
// (a file's, unchecked here) take the corner by corner way.
Box meshFrameTriangleBox(const BvhInput& in, const double origin[3], uint32_t t) {
    const float* p[3];
    for (int j = 0; j < 3; ++j) p[j] = in.positions + 3ull * in.indices[3ull * t + j];
    Box b;
    for (int k = 0; k < 3; ++k) {
        double lo, hi;
        if (origin[k] != 0 && std::isfinite(origin[k])) {
            float flo = kInf, fhi = -kInf;
            for (int j = 0; j < 3; ++j) {
                flo = std::min(flo, p[j][k]);
                fhi = std::max(fhi, p[j][k]);
            }
            lo = origin[k] + double(flo);
            hi = origin[k] + double(fhi);
        } else {
            lo = INFINITY;
            hi = -INFINITY;
            for (int j = 0; j < 3; ++j) {
                const double v = origin[k] + double(p[j][k]);
                lo = std::min(lo, v);
                hi = std::max(hi, v);
            }
        }
        b.lo[k] = floorFloat(lo);
        b.hi[k] = ceilFloat(hi);
    }
    return b;
}

void setEmpty(ivm_bvh_node& n, uint32_t s) {
    for (int k = 0; k < 3; ++k) n.bounds_lo[k][s] = n.bounds_hi[k][s] = 0.0f;
    n.child[s] = IVM_BVH_EMPTY;
    n.meta[s] = 0;
}

// One wide node into its file element: empty slots zeroed, boxes copied, inner links offset by
// `inner_base` (the element of the tree's node 0); `leaf(slot, &child, &meta)` encodes every other
// slot, which is what differs between format 1's levels and format 2.
template <class LeafLink>
void writeNode(const WideNode& w, uint32_t inner_base, const LeafLink& leaf, ivm_bvh_node& n) {
    for (uint32_t s = 0; s < IVM_BVH_WIDTH; ++s) {
        if (s >= w.used) {
            setEmpty(n, s);
            continue;
        }
        const Slot& sl = w.slots[s];
        for (int k = 0; k < 3; ++k) {
            n.bounds_lo[k][s] = sl.box.lo[k];
            n.bounds_hi[k][s] = sl.box.hi[k];
        }
        if (sl.kind == Slot::kInner) {
            n.child[s] = inner_base + sl.link;
            n.meta[s] = IVM_BVH_META_INNER;
        } else {
            leaf(sl, &n.child[s], &n.meta[s]);
        }
    }
}

}  // namespace

ivm_bvh_header WideBvh::header() const {
    ivm_bvh_header h;
    std::memcpy(&h, elements.data(), sizeof h);
    return h;
}

BvhInput bvhInputOf(const ivm_file& f) {
    BvhInput in;
    in.cluster_count = f.cluster_count;
    in.triangle_count = f.triangle_count;
    in.clusters = f.clusters;
    in.indices = f.indices;
    in.positions = f.positions;
    in.triangle_flags = f.triangle_flags;
    return in;
}

bool oneLevelFits(uint32_t cluster_count) { return cluster_count <= IVM_BVH_LEAF_MAX_CLUSTERS; }

std::vector<WideNodeSlots> collapseByCost(const BvhBuild& bin) {
    std::vector<WideNodeSlots> out;
    if (bin.nodes.empty()) return out;
    CollapsePlan plan;
    plan.allocate(bin.nodes.size());
    for (size_t n = bin.nodes.size(); n-- > 0;) planNode(bin.nodes.data(), n, &plan);
    std::vector<uint32_t> queue{0};
    for (size_t q = 0; q < queue.size(); ++q) {
        WideNodeSlots w;
        w.node = queue[q];
        uint32_t kids[IVM_BVH_WIDTH], used = 0;
        if (bin.nodes[w.node].isLeaf())
            kids[used++] = w.node;
        else
            cutSlots(bin.nodes.data(), plan, w.node, plan.width[w.node], kids, &used);
        for (uint32_t s = 0; s < used; ++s) {
            w.slots.push_back(kids[s]);
            if (!bin.nodes[kids[s]].isLeaf()) queue.push_back(kids[s]);
        }
        out.push_back(w);
    }
    return out;
}

namespace {

BvhSettings clusterTreeSettings(const WideBvhSettings& settings) {
    BvhSettings bottom;
    bottom.max_leaf_size = std::clamp<uint32_t>(settings.max_leaf_triangles, 1, IVM_BVH_MAX_LEAF_TRIANGLES);
    bottom.bins = settings.bins;
    // A SIMD leaf tests up to eight records for about the price of one node visit, so splitting a set
    // that fits one leaf never pays: with a node costing as much as a full leaf, SAH keeps such sets whole.
    bottom.traversal_cost = static_cast<float>(bottom.max_leaf_size);
    return bottom;
}

// Nodes of many small trees, one after another, in blocks that never move (so a tree's nodes stay
// where take() put them) and are never zero-filled: each node is written once by its copy. A block
// of 8 MiB (huge-page advised where aligned) holds about the trees of 25k clusters.
class NodeBlocks {
public:
    // Room for n nodes, contiguous.
    BvhNode* take(size_t n) {
        if (n > room_) {
            const size_t count = std::max(kBlockNodes, n);
            blocks_.emplace_back();
            blocks_.back().reserve(count * sizeof(BvhNode), false);  // no parallel touch: inside a task
            at_ = reinterpret_cast<BvhNode*>(blocks_.back().data());
            room_ = count;
        }
        BvhNode* const p = at_;
        at_ += n;
        room_ -= n;
        return p;
    }

private:
    static constexpr size_t kBlockNodes = (size_t{8} << 20) / sizeof(BvhNode);
    std::vector<UninitBuffer> blocks_;
    BvhNode* at_ = nullptr;
    size_t room_ = 0;
};

// Format 2 (SPEC 6.9.1). One binary tree: the top SAH over the clusters' mesh-frame boxes (one
// cluster a leaf), each leaf replaced by its cluster's SAH tree over its triangles' mesh-frame
// boxes, so every cluster is one subtree. Its depth-first leaf order is the file's triangle order
// (clusters in it, each cluster's triangles in it, degenerate ones after its leaves), so that the
// depth-first walk of the collapsed tree meets the leaves in ascending triangle order.
WideBvh buildOneLevel(const BvhInput& in, const WideBvhSettings& settings, tbb::task_arena& arena) {
    const uint32_t nc = in.cluster_count;
    // The per-cluster trees, each built into its thread's reused BvhBuild and copied out: no
    // allocation per cluster (a BvhBuild each was three, 90k clusters on the dragon, all freed again
    // after the join). Their leaf orders go into one array shared by all clusters, at places fixed
    // by the triangle counts before it (n triangles, n entries at most). Their nodes go one after
    // another into their thread's blocks (NodeBlocks), which hold only the nodes built: a shared
    // array with 2n places per cluster (the most a tree over n triangles can have) was 56 MB for the
    // dragon's 236k nodes (7.5 MB), and as each cluster wrote its first node every page of it was
    // fresh memory to be faulted in and zeroed (in a one-shot run 0.14 s of one thread's time, most
    // of it the kernel's zeroing of huge pages). Where a thread's nodes go never shows in the output:
    // the joined tree below copies every cluster's nodes to places fixed by the top tree.
    struct TreeScratch {
        BvhBuild build;
        std::vector<Box> boxes;
        std::vector<uint32_t> slots;
        NodeBlocks nodes;
    };
    struct ClusterTree {
        const BvhNode* nodes = nullptr;  // node_count nodes, in a NodeBlocks block
        uint32_t first_prim = 0;
        uint32_t node_count = 0, prim_count = 0;
        uint32_t triangle_count = 0;  // the cluster's, degenerate ones included (prim_count without)
    };
    std::vector<ClusterTree> trees(nc);  // by input cluster
    size_t prim_room = 0;  // at most in.triangle_count: fits 32 bits
    for (uint32_t c = 0; c < nc; ++c) {
        trees[c].first_prim = static_cast<uint32_t>(prim_room);
        trees[c].triangle_count = in.clusters[c].triangle_count;
        prim_room += in.clusters[c].triangle_count;
    }
    UninitBuffer prim_store;
    prim_store.reserve(prim_room * sizeof(uint32_t), false);
    uint32_t* const tree_order = reinterpret_cast<uint32_t*>(prim_store.data());  // input triangle indices
    tbb::enumerable_thread_specific<TreeScratch> scratches;
    const BvhSettings bottom = clusterTreeSettings(settings);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<uint32_t>(0, nc), [&](const tbb::blocked_range<uint32_t>& r) {
            TreeScratch& scratch = scratches.local();
            for (uint32_t c = r.begin(); c != r.end(); ++c) {
                const ivm_cluster& cl = in.clusters[c];
                scratch.boxes.clear();
                scratch.slots.clear();
                for (uint32_t t = cl.first_triangle; t < cl.first_triangle + cl.triangle_count; ++t) {
                    if (in.triangle_flags[t] & IVM_TRI_DEGENERATE) continue;  // never hit: in no leaf
                    scratch.boxes.push_back(meshFrameTriangleBox(in, cl.origin, t));
                    scratch.slots.push_back(t);
                }
                if (scratch.boxes.empty()) continue;
                buildBvh(scratch.boxes, bottom, &scratch.build);
                ClusterTree& tree = trees[c];
                tree.node_count = static_cast<uint32_t>(scratch.build.nodes.size());
                tree.prim_count = static_cast<uint32_t>(scratch.build.order.size());
                BvhNode* const nodes = scratch.nodes.take(tree.node_count);
                std::copy(scratch.build.nodes.begin(), scratch.build.nodes.end(), nodes);
                tree.nodes = nodes;
                uint32_t* const order = tree_order + tree.first_prim;
                for (uint32_t i = 0; i < tree.prim_count; ++i)
                    order[i] = scratch.slots[scratch.build.order[i]];  // local primitive -> input triangle
            }
        });
    });

    // The clusters with something to hit, in input order, and their trees' root boxes.
    std::vector<Box> top_boxes;
    std::vector<uint32_t> top_clusters;
    arena.execute([&] {
        exclusiveScan<uint32_t>(
            nc, [&](size_t c) { return uint32_t{trees[c].node_count != 0}; },
            [&](uint32_t total) {
                top_boxes.resize(total);
                top_clusters.resize(total);
            },
            [&](size_t c, uint32_t at) {
                if (!trees[c].node_count) return;
                top_boxes[at] = trees[c].nodes[0].box;
                top_clusters[at] = static_cast<uint32_t>(c);
            });
    });
    BvhSettings top_settings;
    top_settings.max_leaf_size = 1;
    top_settings.bins = settings.bins;
    BvhBuild top;
    arena.execute([&] { top = buildBvh(top_boxes, top_settings); });

    // The joined binary tree, depth-first as BvhBuild's: a top leaf becomes its cluster's tree. The
    // top tree's nodes are stored in depth-first order already, so a prefix sum over them in array
    // order gives where each lands (its own index plus the cluster trees that the leaves before it
    // expand to) and which new cluster index each leaf is (the leaves before it); then every node is
    // copied in parallel into its place. Same nodes as a depth-first walk appending node by node
    // (the first version).
    const uint32_t top_count = static_cast<uint32_t>(top.nodes.size());
    struct JoinSum {
        uint64_t nodes = 0, leaves = 0;
        JoinSum& operator+=(const JoinSum& o) {
            nodes += o.nodes;
            leaves += o.leaves;
            return *this;
        }
    };
    std::vector<uint32_t> joined_at(top_count);  // joined index of each top node
    std::vector<uint32_t> leaf_cluster;           // by new cluster index: its input cluster
    std::vector<uint32_t> cluster_node_at;        // by new cluster index: its root's joined index
    std::vector<uint32_t> top_leaf_index(top_count);  // by top leaf: its new cluster index
    const auto leafCluster = [&](uint32_t b) { return top_clusters[top.order[top.nodes[b].first_or_second]]; };
    JoinSum joined_size;
    arena.execute([&] {
        joined_size = exclusiveScan<JoinSum>(
            top_count,
            [&](size_t b) {
                if (!top.nodes[b].isLeaf()) return JoinSum{1, 0};
                return JoinSum{trees[leafCluster(static_cast<uint32_t>(b))].node_count, 1};
            },
            [&](const JoinSum& total) {
                leaf_cluster.resize(total.leaves);
                cluster_node_at.resize(total.leaves);
            },
            [&](size_t b, const JoinSum& before) {
                joined_at[b] = static_cast<uint32_t>(before.nodes);
                if (!top.nodes[b].isLeaf()) return;
                top_leaf_index[b] = static_cast<uint32_t>(before.leaves);
                leaf_cluster[before.leaves] = leafCluster(static_cast<uint32_t>(b));
                cluster_node_at[before.leaves] = static_cast<uint32_t>(before.nodes);
            });
    });
    const uint32_t referenced = static_cast<uint32_t>(leaf_cluster.size());
    const size_t joined_count = joined_size.nodes;

    // Cluster order: the referenced ones as the joined leaves meet them, then the rest (nothing to
    // hit: no tree) in input order. Triangle order: cluster by cluster in the new order, leaf order
    // first, degenerate ones after; each cluster's slots start at the sum of the triangle counts
    // before it.
    WideBvh out;
    out.cluster_order = leaf_cluster;
    for (uint32_t c = 0; c < nc; ++c)
        if (!trees[c].node_count) out.cluster_order.push_back(c);
    std::vector<uint32_t> first_slot(nc);
    arena.execute([&] {
        exclusiveScan<uint64_t>(
            nc, [&](size_t j) { return uint64_t{trees[out.cluster_order[j]].triangle_count}; },
            [&](uint64_t total) { resizeLarge(&out.triangle_order, total); },
            [&](size_t j, uint64_t before) { first_slot[j] = static_cast<uint32_t>(before); });
    });

    // The joined nodes and the collapse's plan of them. A joined leaf's first_or_second is its first
    // triangle's slot in the new triangle order (the referenced cluster's first slot plus the leaf's
    // place in its tree's order) and `leaf_cluster_of` its new cluster index: what the leaf's file
    // slot stores, looked up directly (a binary search over the clusters per leaf slot was two
    // thirds of the node writes' time). Every entry that is read is written first, so none of it is
    // zero-filled (22 MB on the dragon, on one thread).
    UninitBuffer joined_storage, leaf_cluster_storage;
    CollapsePlan plan;
    std::vector<uint32_t> cluster_max_leaf(referenced);  // by new cluster index: its largest leaf
    arena.execute([&] {
        joined_storage.reserve(joined_count * sizeof(BvhNode));
        leaf_cluster_storage.reserve(joined_count * sizeof(uint32_t));
        plan.allocate(joined_count);
    });
    BvhNode* const joined = reinterpret_cast<BvhNode*>(joined_storage.data());
    uint32_t* const leaf_cluster_of = reinterpret_cast<uint32_t*>(leaf_cluster_storage.data());
    // Copied and planned children first, along the top tree (childrenFirst): a top leaf's cluster
    // tree (and its triangles' order), then the top nodes above it, while their children's plans
    // are still in the cache (a pass over the top nodes after all the clusters missed the cache at
    // nearly every node).
    // Cluster j's degenerate triangles, at its slots from `slot` on (after its tree's triangles).
    const auto appendDegenerate = [&](uint32_t j, uint32_t slot) {
        const uint32_t c = out.cluster_order[j];
        if (trees[c].prim_count == trees[c].triangle_count) return;  // none (most clusters): no scan
        const ivm_cluster& cl = in.clusters[c];
        for (uint32_t t = cl.first_triangle; t < cl.first_triangle + cl.triangle_count; ++t)
            if (in.triangle_flags[t] & IVM_TRI_DEGENERATE) out.triangle_order[slot++] = t;
    };
    // The leaves are met in descending j (childrenFirst walks from the back), each cluster's tree
    // and leaf order at a place of their own (the input cluster order): their loads, a few cache
    // misses per cluster, were most of this pass's time. So two clusters ahead the tree's record is
    // asked for, one ahead what it points to.
    const auto copyCluster = [&](uint32_t j) {
        if (j >= 2) __builtin_prefetch(&trees[leaf_cluster[j - 2]]);
        if (j >= 1) {
            const ClusterTree& next = trees[leaf_cluster[j - 1]];
            __builtin_prefetch(next.nodes);
            __builtin_prefetch(tree_order + next.first_prim);
        }
        const ClusterTree& t = trees[leaf_cluster[j]];
        const uint32_t node_base = cluster_node_at[j], slot_base = first_slot[j];
        BvhNode* dst = joined + node_base;
        for (uint32_t b = 0; b < t.node_count; ++b) {
            BvhNode n = t.nodes[b];
            if (n.isLeaf()) {
                n.first_or_second += slot_base;
                leaf_cluster_of[node_base + b] = j;
            } else {
                n.first_or_second += node_base;
            }
            *dst++ = n;
        }
        uint32_t most = 0;
        for (size_t b = t.node_count; b-- > 0;) {
            planNode(joined, node_base + b, &plan);
            if (t.nodes[b].isLeaf()) most = std::max(most, t.nodes[b].count);
        }
        cluster_max_leaf[j] = most;
        const uint32_t* const order = tree_order + t.first_prim;
        std::copy(order, order + t.prim_count, out.triangle_order.data() + slot_base);
        appendDegenerate(j, slot_base + t.prim_count);
    };
    if (top_count)
        arena.execute([&] {
            childrenFirst(top.nodes.data(), 0, top_count, [&](uint32_t b) {
                const BvhNode& tn = top.nodes[b];
                if (tn.isLeaf()) {
                    copyCluster(top_leaf_index[b]);
                    return;
                }
                BvhNode n = tn;
                n.first_or_second = joined_at[tn.first_or_second];
                joined[joined_at[b]] = n;
                planNode(joined, joined_at[b], &plan);
            });
        });
    arena.execute([&] {  // the clusters without a tree: all their triangles are degenerate
        tbb::parallel_for(tbb::blocked_range<uint32_t>(referenced, nc, 256), [&](const tbb::blocked_range<uint32_t>& r) {
            for (uint32_t j = r.begin(); j != r.end(); ++j) appendDegenerate(j, first_slot[j]);
        });
    });

    uint32_t depth = 0;
    const std::vector<WideChoice> wide = collapseByLevel(joined, joined_count, plan, &depth, arena);

    // Wide nodes in breadth-first order into the elements, written in parallel, each by one task
    // (writeNode writes every byte of an element). Element 0 is the header, written below.
    const uint32_t node_count = static_cast<uint32_t>(wide.size());
    resizeLarge(&out.elements, 1 + size_t{node_count});
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<uint32_t>(0, node_count, 1024), [&](const tbb::blocked_range<uint32_t>& r) {
            for (uint32_t i = r.begin(); i != r.end(); ++i) {
                const WideChoice& c = wide[i];
                WideNode wn;
                wn.used = c.used;
                uint32_t next_inner = c.first_child;
                for (uint32_t s = 0; s < c.used; ++s) {
                    const uint32_t kid = c.kids[s];
                    const BvhNode& k = joined[kid];
                    Slot& sl = wn.slots[s];
                    sl.box = k.box;
                    if (k.isLeaf()) {
                        sl.kind = Slot::kLeaf;
                        sl.count = k.count;
                        sl.link = kid;  // the joined node: its slot and cluster are looked up below
                    } else {
                        sl.kind = Slot::kInner;
                        sl.link = next_inner++;
                    }
                }
                writeNode(wn, 1, [&](const Slot& sl, uint32_t* child, uint32_t* meta) {
                    *child = joined[sl.link].first_or_second;
                    *meta = IVM_BVH_META_LEAF | leaf_cluster_of[sl.link] << IVM_BVH_LEAF_CLUSTER_SHIFT | (sl.count - 1);
                }, out.elements[1 + size_t{i}]);
            }
        });
    });
    uint32_t max_leaf = 0;
    for (const uint32_t m : cluster_max_leaf) max_leaf = std::max(max_leaf, m);

    ivm_bvh_header h;
    std::memset(&h, 0, sizeof h);
    h.width = IVM_BVH_WIDTH;
    h.top_node_count = node_count;
    h.max_leaf_triangles = max_leaf;
    h.top_depth = depth;
    if (node_count)
        for (int k = 0; k < 3; ++k) {
            h.bounds_lo[k] = joined[0].box.lo[k];
            h.bounds_hi[k] = joined[0].box.hi[k];
        }
    std::memcpy(out.elements.data(), &h, sizeof h);
    return out;
}

// buildWideBvh, its parallel loops run in `arena`.
WideBvh buildInArena(const BvhInput& in, const WideBvhSettings& settings, tbb::task_arena& arena) {
    const uint32_t nc = in.cluster_count;
    if (settings.layout == BvhLayout::kOneLevel && oneLevelFits(nc)) return buildOneLevel(in, settings, arena);
    std::vector<WideTree> trees(nc);
    const BvhSettings bottom = clusterTreeSettings(settings);
    // boxes/slots: one allocation per task, reused cluster after cluster.
    auto buildCluster = [&](uint32_t c, std::vector<Box>& boxes, std::vector<uint32_t>& slots) {
        const ivm_cluster& cl = in.clusters[c];
        boxes.clear();
        slots.clear();
        boxes.reserve(cl.triangle_count);
        slots.reserve(cl.triangle_count);
        for (uint32_t t = cl.first_triangle; t < cl.first_triangle + cl.triangle_count; ++t) {
            if (in.triangle_flags[t] & IVM_TRI_DEGENERATE) continue;  // never hit: in no leaf
            boxes.push_back(triangleBox(in, t));
            slots.push_back(t);
        }
        trees[c] = collapse(buildBvh(boxes, bottom));
        for (uint32_t& o : trees[c].order) o = slots[o];  // local primitive -> input triangle
    };
    {
        arena.execute([&] {
            tbb::parallel_for(tbb::blocked_range<uint32_t>(0, nc), [&](const tbb::blocked_range<uint32_t>& r) {
                std::vector<Box> boxes;
                std::vector<uint32_t> slots;
                for (uint32_t c = r.begin(); c != r.end(); ++c) buildCluster(c, boxes, slots);
            });
        });
    }

    // Top level over the clusters that have something to hit, boxes in the mesh frame.
    std::vector<Box> top_boxes;
    std::vector<uint32_t> top_clusters;
    for (uint32_t c = 0; c < nc; ++c) {
        if (trees[c].nodes.empty()) continue;
        const Box& local = trees[c].root_box;
        Box mesh;
        for (int k = 0; k < 3; ++k) {
            mesh.lo[k] = roundDown(in.clusters[c].origin[k] + double(local.lo[k]));
            mesh.hi[k] = roundUp(in.clusters[c].origin[k] + double(local.hi[k]));
        }
        top_boxes.push_back(mesh);
        top_clusters.push_back(c);
    }
    BvhSettings top_settings;
    top_settings.max_leaf_size = 1;
    top_settings.bins = settings.bins;
    const WideTree top = collapse(buildBvh(top_boxes, top_settings));

    WideBvh out;
    // Cluster order: referenced ones in the scan order of their references (top.order), then the rest.
    std::vector<uint32_t> new_index(nc, UINT32_MAX);
    for (uint32_t i = 0; i < top.order.size(); ++i) {
        const uint32_t c = top_clusters[top.order[i]];
        new_index[c] = static_cast<uint32_t>(out.cluster_order.size());
        out.cluster_order.push_back(c);
    }
    for (uint32_t c = 0; c < nc; ++c)
        if (new_index[c] == UINT32_MAX) {
            new_index[c] = static_cast<uint32_t>(out.cluster_order.size());
            out.cluster_order.push_back(c);
        }
    // Triangle order: cluster by cluster in the new order, leaf order first, degenerate ones after.
    std::vector<uint32_t> new_first(nc);  // by new cluster index
    out.triangle_order.reserve(in.triangle_count);
    for (uint32_t j = 0; j < nc; ++j) {
        const uint32_t c = out.cluster_order[j];
        const ivm_cluster& cl = in.clusters[c];
        new_first[j] = static_cast<uint32_t>(out.triangle_order.size());
        out.triangle_order.insert(out.triangle_order.end(), trees[c].order.begin(), trees[c].order.end());
        for (uint32_t t = cl.first_triangle; t < cl.first_triangle + cl.triangle_count; ++t)
            if (in.triangle_flags[t] & IVM_TRI_DEGENERATE) out.triangle_order.push_back(t);
    }

    // Elements: header, top nodes, then bottom trees in reference order.
    const uint32_t top_count = static_cast<uint32_t>(top.nodes.size());
    std::vector<uint32_t> tree_base(nc, 0);  // by new cluster index
    uint64_t cursor = 1 + uint64_t{top_count};
    uint32_t bottom_depth = 0, max_leaf = 0;
    for (uint32_t j = 0; j < top.order.size(); ++j) {
        const WideTree& t = trees[out.cluster_order[j]];
        tree_base[j] = static_cast<uint32_t>(cursor);
        cursor += t.nodes.size();
        bottom_depth = std::max(bottom_depth, t.depth);
        max_leaf = std::max(max_leaf, t.max_leaf);
    }
    resizeLarge(&out.elements, top_count ? cursor : 1);  // zeroed: every unused byte stays 0

    auto emit = [&](const WideTree& t, uint32_t base, bool top_level, uint32_t cluster_new) {
        for (uint32_t i = 0; i < t.nodes.size(); ++i) {
            writeNode(t.nodes[i], base, [&](const Slot& sl, uint32_t* child, uint32_t* meta) {
                if (top_level) {
                    const uint32_t j = sl.link;  // position in top.order = new cluster index
                    *child = tree_base[j];
                    *meta = IVM_BVH_META_CLUSTER | j;
                } else {
                    *child = new_first[cluster_new] + sl.link;
                    *meta = sl.count;
                }
            }, out.elements[base + i]);
        }
    };
    if (top_count) {
        emit(top, 1, true, 0);
        // Each bottom tree fills its own elements: in parallel, the same bytes.
        arena.execute([&] {
            tbb::parallel_for(tbb::blocked_range<uint32_t>(0, static_cast<uint32_t>(top.order.size()), 256),
                              [&](const tbb::blocked_range<uint32_t>& r) {
                                  for (uint32_t j = r.begin(); j != r.end(); ++j)
                                      emit(trees[out.cluster_order[j]], tree_base[j], false, j);
                              });
        });
    }

    ivm_bvh_header h;
    std::memset(&h, 0, sizeof h);
    h.width = IVM_BVH_WIDTH;
    h.top_node_count = top_count;
    h.cluster_refs = static_cast<uint32_t>(top.order.size());
    h.max_leaf_triangles = max_leaf;
    h.top_depth = top.depth;
    h.bottom_depth = bottom_depth;
    if (top_count)
        for (int k = 0; k < 3; ++k) {
            h.bounds_lo[k] = top.root_box.lo[k];
            h.bounds_hi[k] = top.root_box.hi[k];
        }
    std::memcpy(out.elements.data(), &h, sizeof h);
    return out;
}

}  // namespace

WideBvh buildWideBvh(const BvhInput& in, const WideBvhSettings& settings) {
    if (settings.threads) {
        tbb::task_arena arena(static_cast<int>(settings.threads));
        return buildInArena(in, settings, arena);
    }
    // threads 0: the caller's arena, so a caller that limits its threads (the converter's -j jobs,
    // bench_convert_stages' one-thread column) limits this build too; an arena of its own with
    // automatic concurrency took every core whatever the caller's arena allowed.
    tbb::task_arena arena(tbb::task_arena::attach{});
    return buildInArena(in, settings, arena);
}

}  // namespace ivm
