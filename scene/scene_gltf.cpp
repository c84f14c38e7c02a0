// glTF 2.0 scenes for the renderer: nodes and transforms (instances), meshes (converted to .ivm in
// process, or an existing .ivm named by the mesh's extras {"ivm": "file.ivm"}), materials, cameras,
// KHR_lights_punctual, KHR_materials_transmission / _ior / _emissive_strength.
//
// Unlike the converter's importer (tool/import/gltf.cpp), which flattens a whole file into one mesh,
// this keeps each glTF mesh as one .ivm in its own coordinates and each node that uses it as one
// instance, so the tracer's two-level structure gains a small third level over instances. It reads
// the geometry itself, for TRIANGLES primitives with float VEC3 positions (and optional float VEC3
// NORMAL, kept per source triangle for shading) and unsigned indices (or
// none); anything else (strips, quantized or Draco-compressed positions, sparse accessors) is refused
// with a message: convert such a mesh with `ivm convert` and reference the .ivm from extras.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>

#include "import/tinygltf_private.h"
#include "scene.h"

namespace ivm::scene {
namespace {

using Model = ivm_tinygltf::Model;

bool ignoreImage(ivm_tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int,
                 void*) {
    return true;
}

std::string directoryOf(const std::string& path) {
    const size_t slash = path.find_last_of('/');
    return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

// Column-major 4x4 (glTF) to Affine.
Affine fromColumnMajor(const double* c) {
    Affine a;
    for (int row = 0; row < 3; ++row)
        for (int col = 0; col < 3; ++col) a.m[3 * row + col] = c[4 * col + row];
    a.t = {c[12], c[13], c[14]};
    return a;
}

bool localTransform(const ivm_tinygltf::Node& node, Affine* out, std::string* error) {
    if (!node.matrix.empty()) {
        if (node.matrix.size() != 16) {
            *error = "node '" + node.name + "' has a matrix of " + std::to_string(node.matrix.size()) + " numbers";
            return false;
        }
        *out = fromColumnMajor(node.matrix.data());
        return true;
    }
    Affine t, r, s;
    if (node.translation.size() == 3) t.t = {node.translation[0], node.translation[1], node.translation[2]};
    if (node.scale.size() == 3) {
        s.m[0] = node.scale[0];
        s.m[4] = node.scale[1];
        s.m[8] = node.scale[2];
    }
    if (node.rotation.size() == 4) {
        double x = node.rotation[0], y = node.rotation[1], z = node.rotation[2], w = node.rotation[3];
        const double l = std::sqrt(x * x + y * y + z * z + w * w);
        if (l > 0) x /= l, y /= l, z /= l, w /= l;
        const double m[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - z * w),     2 * (x * z + y * w),
                             2 * (x * y + z * w),     1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                             2 * (x * z - y * w),     2 * (y * z + x * w),     1 - 2 * (x * x + y * y)};
        std::memcpy(r.m, m, sizeof m);
    }
    *out = t * r * s;
    for (double v : out->m)
        if (!std::isfinite(v)) {
            *error = "node '" + node.name + "' has a non-finite transform";
            return false;
        }
    return true;
}

double number(const ivm_tinygltf::Value& object, const char* key, double fallback) {
    if (!object.IsObject() || !object.Has(key)) return fallback;
    const auto& v = object.Get(key);
    return v.IsNumber() ? v.GetNumberAsDouble() : fallback;
}

Material material(const ivm_tinygltf::Material& m) {
    Material out;
    const auto& pbr = m.pbrMetallicRoughness;
    if (pbr.baseColorFactor.size() >= 3) out.base_color = {pbr.baseColorFactor[0], pbr.baseColorFactor[1], pbr.baseColorFactor[2]};
    out.metallic = std::clamp(pbr.metallicFactor, 0.0, 1.0);
    out.roughness = std::clamp(pbr.roughnessFactor, 0.0, 1.0);
    double strength = 1;
    const auto es = m.extensions.find("KHR_materials_emissive_strength");
    if (es != m.extensions.end()) strength = number(es->second, "emissiveStrength", 1.0);
    if (m.emissiveFactor.size() == 3) out.emission = Vec3{m.emissiveFactor[0], m.emissiveFactor[1], m.emissiveFactor[2]} * strength;
    const auto tr = m.extensions.find("KHR_materials_transmission");
    if (tr != m.extensions.end()) out.transmission = std::clamp(number(tr->second, "transmissionFactor", 0.0), 0.0, 1.0);
    const auto ior = m.extensions.find("KHR_materials_ior");
    if (ior != m.extensions.end()) out.ior = number(ior->second, "ior", 1.5);
    if (!(out.ior >= 1.0)) out.ior = 1.5;
    out.double_sided = m.doubleSided;
    return out;
}

// Bounds-checked accessor element pointer, or null.
const uint8_t* element(const Model& model, int accessor_index, size_t i, size_t element_size, size_t* count) {
    if (accessor_index < 0 || size_t(accessor_index) >= model.accessors.size()) return nullptr;
    const auto& acc = model.accessors[size_t(accessor_index)];
    if (acc.sparse.isSparse || acc.bufferView < 0 || size_t(acc.bufferView) >= model.bufferViews.size()) return nullptr;
    const auto& view = model.bufferViews[size_t(acc.bufferView)];
    if (view.buffer < 0 || size_t(view.buffer) >= model.buffers.size()) return nullptr;
    const auto& buffer = model.buffers[size_t(view.buffer)].data;
    const size_t stride = view.byteStride ? view.byteStride : element_size;
    *count = acc.count;
    if (acc.count == 0) return nullptr;
    const uint64_t last = uint64_t(view.byteOffset) + acc.byteOffset + uint64_t(acc.count - 1) * stride + element_size;
    if (last > buffer.size() || view.byteOffset + view.byteLength > buffer.size() ||
        acc.byteOffset + uint64_t(acc.count - 1) * stride + element_size > view.byteLength)
        return nullptr;
    return buffer.data() + view.byteOffset + acc.byteOffset + i * stride;
}

struct Loader {
    const Model& model;
    std::string directory;
    Scene* scene;
    std::map<int, uint32_t> mesh_index;                      // glTF mesh -> scene mesh
    std::map<int, std::vector<double>> positions_of;         // glTF mesh -> mesh-space positions
    std::map<int, std::vector<uint32_t>> indices_of;
    std::map<int, std::vector<uint32_t>> triangle_material;  // per triangle: scene material

    std::string meshName(int m) const {
        const std::string& n = model.meshes[size_t(m)].name;
        return "mesh " + std::to_string(m) + (n.empty() ? "" : " (\"" + n + "\")");
    }

    bool readMesh(int m, std::string* error) {
        const auto& gm = model.meshes[size_t(m)];
        Mesh mesh;
        if (gm.extras.IsObject() && gm.extras.Has("ivm") && gm.extras.Get("ivm").IsString()) {
            if (!openMesh(directory + gm.extras.Get("ivm").Get<std::string>(), &mesh, error)) return false;
            const uint32_t mat = gm.primitives.empty() || gm.primitives[0].material < 0 ? 0u : uint32_t(gm.primitives[0].material + 1);
            mesh.first_source_triangle = {0};
            mesh.primitive_material = {mat};
            // An emissive .ivm: its triangles become area lights like a converted mesh's, so its
            // positions (float64: frame + cluster origin + VPOS) and indices are kept for
            // addAreaLights. Only then: a big non-emissive .ivm is never copied.
            if (mat < scene->materials.size() && scene->materials[mat].emissive()) ivmTriangles(mesh.file, m, mat);
        } else {
            std::vector<double> positions, normals;  // normals: per vertex, zero without NORMAL
            bool any_normal = false;
            std::vector<uint32_t> indices, materials;
            for (size_t p = 0; p < gm.primitives.size(); ++p) {
                const auto& prim = gm.primitives[p];
                const std::string where = meshName(m) + " primitive " + std::to_string(p);
                if (prim.mode != TINYGLTF_MODE_TRIANGLES) {
                    *error = where + ": only TRIANGLES primitives are rendered from glTF (convert the mesh with "
                                     "'ivm convert' and reference the .ivm from the mesh's extras)";
                    return false;
                }
                const auto pos = prim.attributes.find("POSITION");
                if (pos == prim.attributes.end()) {
                    *error = where + " has no POSITION";
                    return false;
                }
                const auto& pa = model.accessors[size_t(pos->second)];
                if (pa.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT || pa.type != TINYGLTF_TYPE_VEC3) {
                    *error = where + ": POSITION must be float VEC3 for the scene renderer (convert the mesh with "
                                     "'ivm convert' and reference the .ivm from extras)";
                    return false;
                }
                size_t count = 0;
                if (!element(model, pos->second, 0, 12, &count)) {
                    *error = where + ": POSITION accessor is empty, sparse or outside its buffer";
                    return false;
                }
                const uint32_t base = uint32_t(positions.size() / 3);
                for (size_t i = 0; i < count; ++i) {
                    size_t c;
                    float f[3];
                    std::memcpy(f, element(model, pos->second, i, 12, &c), 12);
                    for (float v : f) positions.push_back(v);
                }
                const auto nrm = prim.attributes.find("NORMAL");
                if (nrm != prim.attributes.end()) {
                    const auto& na = model.accessors[size_t(nrm->second)];
                    size_t ncount = 0;
                    if (na.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT || na.type != TINYGLTF_TYPE_VEC3 ||
                        !element(model, nrm->second, 0, 12, &ncount) || ncount != count) {
                        *error = where + ": NORMAL must be float VEC3 with one per POSITION, inside its buffer";
                        return false;
                    }
                    for (size_t i = 0; i < count; ++i) {
                        size_t c;
                        float f[3];
                        std::memcpy(f, element(model, nrm->second, i, 12, &c), 12);
                        for (float v : f) normals.push_back(v);
                    }
                    any_normal = true;
                } else {
                    normals.resize(positions.size(), 0.0);
                }
                std::vector<uint32_t> local;
                if (prim.indices >= 0) {
                    const auto& ia = model.accessors[size_t(prim.indices)];
                    const int ct = ia.componentType;
                    const size_t size = ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ? 1 : ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ? 2 : 4;
                    size_t icount = 0;
                    if (!element(model, prim.indices, 0, size, &icount) || ia.type != TINYGLTF_TYPE_SCALAR) {
                        *error = where + ": indices accessor is empty, sparse, not scalar or outside its buffer";
                        return false;
                    }
                    for (size_t i = 0; i < icount; ++i) {
                        size_t c;
                        const uint8_t* e = element(model, prim.indices, i, size, &c);
                        uint32_t v = size == 1 ? e[0] : size == 2 ? uint32_t(e[0] | e[1] << 8) : uint32_t(e[0] | e[1] << 8 | e[2] << 16 | uint32_t(e[3]) << 24);
                        local.push_back(v);
                    }
                } else {
                    for (size_t i = 0; i < count; ++i) local.push_back(uint32_t(i));
                }
                if (local.size() % 3) {
                    *error = where + ": index count " + std::to_string(local.size()) + " is not a multiple of 3";
                    return false;
                }
                for (uint32_t v : local) {
                    if (v >= count) {
                        *error = where + ": index " + std::to_string(v) + " is out of range (" + std::to_string(count) + " vertices)";
                        return false;
                    }
                    indices.push_back(base + v);
                }
                mesh.first_source_triangle.push_back(uint32_t((indices.size() - local.size()) / 3));
                const uint32_t mat = prim.material >= 0 ? uint32_t(prim.material + 1) : 0u;
                mesh.primitive_material.push_back(mat);
                materials.insert(materials.end(), local.size() / 3, mat);
            }
            if (indices.empty()) {
                *error = meshName(m) + " has no triangles";
                return false;
            }
            if (!makeMesh(meshName(m), positions, indices, &mesh, error)) {
                *error = meshName(m) + ": " + *error;
                return false;
            }
            if (any_normal)
                for (uint32_t v : indices)
                    for (int k = 0; k < 3; ++k) {
                        mesh.corner_positions.push_back(positions[3 * size_t(v) + k]);
                        mesh.corner_normals.push_back(normals[3 * size_t(v) + k]);
                    }
            positions_of[m] = std::move(positions);
            indices_of[m] = std::move(indices);
            triangle_material[m] = std::move(materials);
        }
        mesh_index[m] = uint32_t(scene->meshes.size());
        scene->meshes.push_back(std::move(mesh));
        return true;
    }

    // The triangles of a (validated) .ivm in its mesh coordinates, in TRIS order and winding, which
    // is the tracer's (its hit normal is (v1 - v0) x (v2 - v0) of these vertices).
    void ivmTriangles(const ivm_file& f, int m, uint32_t material) {
        std::vector<double>& positions = positions_of[m];
        positions.resize(3 * size_t(f.vertex_count));
        for (uint32_t c = 0; c < f.cluster_count; ++c) {
            const ivm_cluster& cl = f.clusters[c];
            for (uint32_t v = cl.first_vertex; v < cl.first_vertex + cl.vertex_count; ++v)
                for (int k = 0; k < 3; ++k)
                    positions[3 * size_t(v) + k] = f.frame->translation[k] + cl.origin[k] + double(f.positions[3 * size_t(v) + k]);
        }
        indices_of[m].assign(f.indices, f.indices + 3 * size_t(f.triangle_count));
        triangle_material[m].assign(f.triangle_count, material);
    }

    bool visit(int n, const Affine& parent, std::vector<bool>* seen, std::string* error) {
        if (n < 0 || size_t(n) >= model.nodes.size()) {
            *error = "node index " + std::to_string(n) + " is out of range";
            return false;
        }
        if ((*seen)[size_t(n)]) {
            *error = "node " + std::to_string(n) + " is reached twice (the node graph is not a tree)";
            return false;
        }
        (*seen)[size_t(n)] = true;
        const auto& node = model.nodes[size_t(n)];
        Affine local;
        if (!localTransform(node, &local, error)) return false;
        const Affine world = parent * local;
        if (node.mesh >= 0 && size_t(node.mesh) < model.meshes.size()) {
            if (!mesh_index.count(node.mesh) && !readMesh(node.mesh, error)) return false;
            if (!addInstance(scene, mesh_index[node.mesh], world, error)) return false;
            addAreaLights(node.mesh, world);
        }
        if (node.camera >= 0 && size_t(node.camera) < model.cameras.size() && !scene->camera.given) {
            const auto& cam = model.cameras[size_t(node.camera)];
            if (cam.type == "perspective") {
                scene->camera.eye = world.point({0, 0, 0});
                scene->camera.target = scene->camera.eye + normalized(world.vector({0, 0, -1}));
                scene->camera.up = normalized(world.vector({0, 1, 0}));
                scene->camera.yfov_deg = cam.perspective.yfov * 180 / kPi;
                scene->camera.given = true;
            }
        }
        const auto lp = node.extensions.find("KHR_lights_punctual");
        if (lp != node.extensions.end() && lp->second.IsObject() && lp->second.Has("light")) {
            const int li = lp->second.Get("light").GetNumberAsInt();
            if (li < 0 || size_t(li) >= model.lights.size()) {
                *error = "node " + std::to_string(n) + " names light " + std::to_string(li) + ", which does not exist";
                return false;
            }
            const auto& gl = model.lights[size_t(li)];
            PunctualLight l;
            l.type = gl.type == "directional" ? PunctualLight::Type::kDirectional
                     : gl.type == "spot"      ? PunctualLight::Type::kSpot
                                              : PunctualLight::Type::kPoint;
            Vec3 colour{1, 1, 1};
            if (gl.color.size() == 3) colour = {gl.color[0], gl.color[1], gl.color[2]};
            l.intensity = colour * gl.intensity;
            l.range = gl.range;
            l.position = world.point({0, 0, 0});
            l.direction = normalized(world.vector({0, 0, -1}));
            l.inner_cone = gl.spot.innerConeAngle;
            l.outer_cone = gl.spot.outerConeAngle;
            scene->lights.push_back(l);
        }
        for (int child : node.children)
            if (!visit(child, world, seen, error)) return false;
        return true;
    }

    // Emissive triangles of a converted mesh or an emissive .ivm become area lights in world space (glTF emission is
    // from the front side, counter-clockwise, unless the material is double-sided).
    void addAreaLights(int m, const Affine& world) {
        if (!indices_of.count(m)) return;
        const auto& pos = positions_of[m];
        const auto& idx = indices_of[m];
        const auto& mat = triangle_material[m];
        const bool mirror = world.determinant() < 0;
        for (size_t t = 0; t < idx.size() / 3; ++t) {
            const Material& material = scene->materials[mat[t]];
            if (!material.emissive()) continue;
            AreaTriangle a;
            for (int c = 0; c < 3; ++c) {
                const uint32_t v = idx[3 * t + size_t(mirror && c ? 3 - c : c)];
                a.v[c] = world.point({pos[3 * v], pos[3 * v + 1], pos[3 * v + 2]});
            }
            const Vec3 n = cross(a.v[1] - a.v[0], a.v[2] - a.v[0]);
            a.area = 0.5 * length(n);
            if (!(a.area > 0)) continue;
            a.normal = normalized(n);
            a.radiance = material.emission;
            a.double_sided = material.double_sided;
            scene->area_lights.push_back(a);
        }
    }
};

}  // namespace

bool loadGltfScene(const std::string& path, Scene* scene, std::string* error) {
    ivm_tinygltf::TinyGLTF gltf;
    gltf.SetImageLoader(ignoreImage, nullptr);
    Model model;
    std::string err, warn;
    char magic[4] = {0, 0, 0, 0};
    std::ifstream(path, std::ios::binary).read(magic, 4);
    const bool binary = std::memcmp(magic, "glTF", 4) == 0;  // GLB by its bytes, not its name
    const bool ok = binary ? gltf.LoadBinaryFromFile(&model, &err, &warn, path) : gltf.LoadASCIIFromFile(&model, &err, &warn, path);
    if (!ok) {
        *error = "cannot read the glTF scene (" + (err.empty() ? std::string("unknown error") : err) + ")";
        return false;
    }
    scene->path = path;
    scene->materials.assign(1, Material());
    for (const auto& m : model.materials) scene->materials.push_back(material(m));
    Loader loader{model, directoryOf(path), scene, {}, {}, {}, {}};
    std::vector<int> roots;
    const int which = model.defaultScene >= 0 ? model.defaultScene : 0;
    if (!model.scenes.empty() && size_t(which) < model.scenes.size()) {
        roots = model.scenes[size_t(which)].nodes;
    } else {
        std::vector<bool> child(model.nodes.size(), false);
        for (const auto& n : model.nodes)
            for (int c : n.children)
                if (c >= 0 && size_t(c) < child.size()) child[size_t(c)] = true;
        for (size_t i = 0; i < model.nodes.size(); ++i)
            if (!child[i]) roots.push_back(int(i));
    }
    std::vector<bool> seen(model.nodes.size(), false);
    for (int r : roots)
        if (!loader.visit(r, Affine(), &seen, error)) return false;
    if (scene->instances.empty()) {
        *error = "the scene has nothing to render (no node with a mesh)";
        return false;
    }
    return true;
}

}  // namespace ivm::scene
