// Meshes and instances of a scene: in-process conversion of triangles to .ivm, opening .ivm files,
// and the world boxes of instances.
#include "scene.h"

#include <algorithm>
#include <limits>

#include "convert.h"
#include "writer.h"

namespace ivm::scene {

uint32_t Mesh::materialOf(uint32_t source_triangle) const {
    if (primitive_material.empty()) return 0;
    const auto it = std::upper_bound(first_source_triangle.begin(), first_source_triangle.end(), source_triangle);
    const size_t primitive = size_t(it - first_source_triangle.begin()) - 1;
    return primitive_material[std::min(primitive, primitive_material.size() - 1)];
}

bool Mesh::vertexNormal(uint32_t s, Vec3 p, Vec3* normal) const {
    if (size_t(s) * 9 + 9 > corner_normals.size()) return false;
    const double* c = &corner_positions[9 * size_t(s)];
    const double* nv = &corner_normals[9 * size_t(s)];
    const Vec3 a{c[0], c[1], c[2]}, b{c[3], c[4], c[5]}, d{c[6], c[7], c[8]};
    // Barycentric weights from the sub-triangles' signed areas along the triangle's normal.
    const Vec3 g = cross(b - a, d - a);
    const double area2 = dot(g, g);
    if (!(area2 > 0)) return false;
    const double w1 = dot(cross(p - a, d - a), g) / area2, w2 = dot(cross(b - a, p - a), g) / area2, w0 = 1 - w1 - w2;
    const Vec3 n = Vec3{nv[0], nv[1], nv[2]} * w0 + Vec3{nv[3], nv[4], nv[5]} * w1 + Vec3{nv[6], nv[7], nv[8]} * w2;
    if (!(dot(n, n) > 0)) return false;
    *normal = n;
    return true;
}

bool makeMesh(const std::string& name, const std::vector<double>& positions, const std::vector<uint32_t>& indices,
              Mesh* out, std::string* error) {
    SourceMesh source;
    source.path = name;
    source.positions = positions;
    source.indices = indices;
    ConvertSettings settings;
    settings.source_name = name;
    PreparedMesh prepared;
    ConvertStats stats;
    if (!prepareMesh(source, settings, &prepared, &stats, error)) return false;
    out->name = name;
    out->bytes = serializeIvm(prepared, error);
    if (out->bytes.empty()) return false;
    ivm_diagnostic diag;
    ivm_result r = ivm_parse(out->bytes.data(), out->bytes.size(), &out->file, &diag);
    if (r == IVM_OK) r = ivm_validate(&out->file, IVM_CHECK_ALL, &diag);
    if (r != IVM_OK) {
        *error = std::string("the converted mesh is invalid (") + ivm_result_name(r) + ")";
        return false;
    }
    out->tracer = std::make_unique<Tracer>(out->file);
    return true;
}

bool openMesh(const std::string& path, Mesh* out, std::string* error) {
    Finding finding;
    std::string io_error;
    if (!openIvm(path, IVM_CHECK_ALL, &out->mapped, &finding, &io_error)) {
        *error = path + ": " + (io_error.empty() ? formatFinding(finding) : io_error);
        return false;
    }
    out->name = path;
    out->file = out->mapped.file;
    out->tracer = std::make_unique<Tracer>(out->file);
    return true;
}

bool addInstance(Scene* scene, uint32_t mesh, const Affine& world_from_mesh, std::string* error) {
    Instance inst;
    inst.mesh = mesh;
    inst.world_from_mesh = world_from_mesh;
    if (!world_from_mesh.inverse(&inst.mesh_from_world)) {
        *error = "an instance of mesh '" + scene->meshes[mesh].name + "' has a singular transform";
        return false;
    }
    double lo[3], hi[3];
    if (!scene->meshes[mesh].tracer->worldBounds(lo, hi)) return true;  // nothing to hit: no instance needed
    const double inf = std::numeric_limits<double>::infinity();
    inst.lo = {inf, inf, inf};
    inst.hi = {-inf, -inf, -inf};
    for (int corner = 0; corner < 8; ++corner) {
        const Vec3 p = world_from_mesh.point({corner & 1 ? hi[0] : lo[0], corner & 2 ? hi[1] : lo[1], corner & 4 ? hi[2] : lo[2]});
        for (int k = 0; k < 3; ++k) {
            inst.lo[k] = std::min(inst.lo[k], p[k]);
            inst.hi[k] = std::max(inst.hi[k], p[k]);
        }
    }
    // Widen by a relative 1e-9 so that rounding in the transform never clips a hit.
    for (int k = 0; k < 3; ++k) {
        const double pad = 1e-9 * std::max({1.0, std::fabs(inst.lo[k]), std::fabs(inst.hi[k])});
        inst.lo[k] -= pad;
        inst.hi[k] += pad;
    }
    scene->instances.push_back(inst);
    return true;
}

bool Scene::worldBounds(Vec3* lo, Vec3* hi) const {
    if (instances.empty()) return false;
    *lo = instances[0].lo;
    *hi = instances[0].hi;
    for (const Instance& i : instances)
        for (int k = 0; k < 3; ++k) {
            (*lo)[k] = std::min((*lo)[k], i.lo[k]);
            (*hi)[k] = std::max((*hi)[k], i.hi[k]);
        }
    return true;
}

}  // namespace ivm::scene
