#include "support/scene_builder.h"

#include <cmath>
#include <cstring>
#include <fstream>

#include <nlohmann/json.hpp>

namespace ivm::test {

int SceneBuilder::material(const GltfMaterial& m) {
    materials_.push_back(m);
    return int(materials_.size()) - 1;
}

int SceneBuilder::quad(Vec c, Vec a, Vec b, int material) {
    MeshData m;
    for (const Vec& p : {c, Vec{c[0] + a[0], c[1] + a[1], c[2] + a[2]}, Vec{c[0] + a[0] + b[0], c[1] + a[1] + b[1], c[2] + a[2] + b[2]},
                         Vec{c[0] + b[0], c[1] + b[1], c[2] + b[2]}})
        for (double v : p) m.positions.push_back(float(v));
    m.indices = {0, 1, 2, 0, 2, 3};
    m.material = material;
    meshes_.push_back(m);
    return int(meshes_.size()) - 1;
}

int SceneBuilder::quad(Vec c, Vec a, Vec b, int material, const std::array<Vec, 4>& normals) {
    const int mesh = quad(c, a, b, material);
    for (const Vec& n : normals)
        for (double v : n) meshes_[size_t(mesh)].normals.push_back(float(v));
    return mesh;
}

int SceneBuilder::box(Vec lo, Vec hi, int material) {
    MeshData m;
    for (int corner = 0; corner < 8; ++corner)
        for (int k = 0; k < 3; ++k) m.positions.push_back(float((corner >> k) & 1 ? hi[k] : lo[k]));
    // Faces, counter-clockwise seen from outside.
    m.indices = {0, 2, 3, 0, 3, 1, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4, 2, 6, 7, 2, 7, 3, 0, 4, 6, 0, 6, 2, 1, 3, 7, 1, 7, 5};
    m.material = material;
    meshes_.push_back(m);
    return int(meshes_.size()) - 1;
}

int SceneBuilder::node(int mesh, Vec translation, double scale) {
    Node n;
    n.mesh = mesh;
    n.t = translation;
    n.s = scale;
    nodes_.push_back(n);
    return int(nodes_.size()) - 1;
}

namespace {
// The quaternion turning -z into unit `d` (shortest arc).
std::array<double, 4> lookRotation(Vec d) {
    const double l = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (double& v : d) v /= l;
    const Vec from{0, 0, -1};
    const double c = from[0] * d[0] + from[1] * d[1] + from[2] * d[2];
    Vec axis{from[1] * d[2] - from[2] * d[1], from[2] * d[0] - from[0] * d[2], from[0] * d[1] - from[1] * d[0]};
    if (c < -0.999999) return {0, 1, 0, 0};  // half turn about y
    const double w = 1 + c;
    const double n = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2] + w * w);
    return {axis[0] / n, axis[1] / n, axis[2] / n, w / n};
}
}  // namespace

void SceneBuilder::camera(Vec eye, Vec target, Vec up, double yfov_deg) {
    (void)up;  // the camera node's rotation is the shortest arc from -z; tests look along axes
    Node n;
    n.camera = true;
    n.t = eye;
    n.rotation = lookRotation({target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]});
    nodes_.push_back(n);
    yfov_ = yfov_deg;
}

void SceneBuilder::pointLight(Vec position, Vec colour, double intensity) {
    lights_.push_back({"point", colour, intensity});
    Node n;
    n.light = int(lights_.size()) - 1;
    n.t = position;
    nodes_.push_back(n);
}

void SceneBuilder::directionalLight(Vec direction, Vec colour, double intensity) {
    lights_.push_back({"directional", colour, intensity});
    Node n;
    n.light = int(lights_.size()) - 1;
    n.rotation = lookRotation(direction);
    nodes_.push_back(n);
}

std::string SceneBuilder::write(const std::string& dir, const std::string& name) const {
    using nlohmann::json;
    json j;
    j["asset"] = {{"version", "2.0"}};
    std::vector<uint8_t> bin;
    json accessors = json::array(), views = json::array(), meshes = json::array();
    for (const MeshData& m : meshes_) {
        const size_t pos_offset = bin.size();
        bin.resize(pos_offset + 4 * m.positions.size());
        std::memcpy(bin.data() + pos_offset, m.positions.data(), 4 * m.positions.size());
        const size_t idx_offset = bin.size();
        bin.resize(idx_offset + 4 * m.indices.size());
        std::memcpy(bin.data() + idx_offset, m.indices.data(), 4 * m.indices.size());
        float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
        for (size_t i = 0; i < m.positions.size(); ++i) {
            lo[i % 3] = std::min(lo[i % 3], m.positions[i]);
            hi[i % 3] = std::max(hi[i % 3], m.positions[i]);
        }
        views.push_back({{"buffer", 0}, {"byteOffset", pos_offset}, {"byteLength", 4 * m.positions.size()}});
        views.push_back({{"buffer", 0}, {"byteOffset", idx_offset}, {"byteLength", 4 * m.indices.size()}});
        accessors.push_back({{"bufferView", views.size() - 2}, {"componentType", 5126}, {"count", m.positions.size() / 3},
                             {"type", "VEC3"}, {"min", {lo[0], lo[1], lo[2]}}, {"max", {hi[0], hi[1], hi[2]}}});
        accessors.push_back({{"bufferView", views.size() - 1}, {"componentType", 5125}, {"count", m.indices.size()}, {"type", "SCALAR"}});
        json prim = {{"attributes", {{"POSITION", accessors.size() - 2}}}, {"indices", accessors.size() - 1}, {"mode", 4}};
        if (!m.normals.empty()) {
            const size_t normal_offset = bin.size();
            bin.resize(normal_offset + 4 * m.normals.size());
            std::memcpy(bin.data() + normal_offset, m.normals.data(), 4 * m.normals.size());
            views.push_back({{"buffer", 0}, {"byteOffset", normal_offset}, {"byteLength", 4 * m.normals.size()}});
            accessors.push_back({{"bufferView", views.size() - 1}, {"componentType", 5126}, {"count", m.normals.size() / 3}, {"type", "VEC3"}});
            prim["attributes"]["NORMAL"] = accessors.size() - 1;
        }
        if (m.material >= 0) prim["material"] = m.material;
        meshes.push_back({{"primitives", json::array({prim})}});
    }
    std::vector<std::string> used;
    json materials = json::array();
    for (const GltfMaterial& m : materials_) {
        json mj = {{"pbrMetallicRoughness",
                    {{"baseColorFactor", {m.base[0], m.base[1], m.base[2], 1.0}}, {"metallicFactor", m.metallic}, {"roughnessFactor", m.roughness}}},
                   {"emissiveFactor", {m.emissive[0], m.emissive[1], m.emissive[2]}},
                   {"doubleSided", m.double_sided}};
        if (m.emissive_strength != 1) mj["extensions"]["KHR_materials_emissive_strength"] = {{"emissiveStrength", m.emissive_strength}};
        if (m.transmission > 0) {
            mj["extensions"]["KHR_materials_transmission"] = {{"transmissionFactor", m.transmission}};
            mj["extensions"]["KHR_materials_ior"] = {{"ior", m.ior}};
        }
        materials.push_back(mj);
    }
    json nodes = json::array(), roots = json::array();
    for (size_t i = 0; i < nodes_.size(); ++i) {
        const Node& n = nodes_[i];
        json nj = {{"translation", {n.t[0], n.t[1], n.t[2]}}, {"rotation", {n.rotation[0], n.rotation[1], n.rotation[2], n.rotation[3]}}};
        if (n.s != 1) nj["scale"] = {n.s, n.s, n.s};
        if (n.mesh >= 0) nj["mesh"] = n.mesh;
        if (n.camera) nj["camera"] = 0;
        if (n.light >= 0) nj["extensions"]["KHR_lights_punctual"] = {{"light", n.light}};
        nodes.push_back(nj);
        roots.push_back(i);
    }
    j["buffers"] = json::array({{{"uri", name + ".bin"}, {"byteLength", bin.size()}}});
    j["bufferViews"] = views;
    j["accessors"] = accessors;
    j["meshes"] = meshes;
    if (!materials.empty()) j["materials"] = materials;
    j["nodes"] = nodes;
    j["scenes"] = json::array({{{"nodes", roots}}});
    j["scene"] = 0;
    if (yfov_ > 0)
        j["cameras"] = json::array({{{"type", "perspective"}, {"perspective", {{"yfov", yfov_ * M_PI / 180}, {"znear", 0.001}}}}});
    if (!lights_.empty()) {
        json lights = json::array();
        for (const Light& l : lights_) lights.push_back({{"type", l.type}, {"color", {l.colour[0], l.colour[1], l.colour[2]}}, {"intensity", l.intensity}});
        j["extensions"]["KHR_lights_punctual"]["lights"] = lights;
        used.push_back("KHR_lights_punctual");
    }
    for (const GltfMaterial& m : materials_) {
        if (m.transmission > 0) {
            used.push_back("KHR_materials_transmission");
            used.push_back("KHR_materials_ior");
            break;
        }
    }
    if (!used.empty()) j["extensionsUsed"] = used;
    std::ofstream(dir + "/" + name + ".bin", std::ios::binary).write(reinterpret_cast<const char*>(bin.data()), std::streamsize(bin.size()));
    const std::string path = dir + "/" + name + ".gltf";
    std::ofstream(path) << j.dump(1);
    return path;
}

std::string writeSceneFile(const std::string& dir, const std::string& name, const std::string& gltf,
                           const std::string& environment, double env_intensity, const std::string& volume,
                           double density_scale) {
    nlohmann::json j;
    j["gltf"] = gltf;
    if (!environment.empty()) j["environment"] = {{"file", environment}, {"intensity", env_intensity}};
    if (!volume.empty()) j["volume"] = {{"file", volume}, {"density_scale", density_scale}, {"albedo", {0.9, 0.9, 0.9}}};
    const std::string path = dir + "/" + name + ".json";
    std::ofstream(path) << j.dump(1);
    return path;
}

}  // namespace ivm::test
