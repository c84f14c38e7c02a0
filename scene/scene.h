// What the scene renderer draws: meshes (each one .ivm, traced by ivm::Tracer), instances of them
// placed by affine transforms, materials, lights, a camera, and optionally an environment map and a
// participating-medium volume. Filled by loadScene (scene_file.cpp: a JSON scene file or a glTF file).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "environment.h"
#include "math.h"
#include "open_ivm.h"
#include "tracer.h"
#include "volume.h"

namespace ivm::scene {

// glTF's metallic-roughness material, as far as the renderer simulates it (docs/scene-format.md):
// a diffuse lobe base * (1 - metallic) * (1 - transmission); a metal lobe weighted by metallic with
// f0 = base: a mirror when roughness <= kMirrorRoughness, otherwise glTF's GGX specular lobe
// (brdf.h); a smooth dielectric (Fresnel reflection + refraction with `ior`) weighted by transmission.
struct Material {
    Vec3 base_color{0.8, 0.8, 0.8};
    double metallic = 0, roughness = 1;
    Vec3 emission{0, 0, 0};  // emitted radiance (emissiveFactor * KHR_materials_emissive_strength)
    double transmission = 0, ior = 1.5;
    bool double_sided = false;

    // Below this roughness (alpha = 2.5e-3) the lobe is narrower than the light sampling of the
    // direct terms can resolve without fireflies; it is drawn as a perfect mirror.
    static constexpr double kMirrorRoughness = 0.05;
    bool emissive() const { return maxComponent(emission) > 0; }
    double mirrorWeight() const { return roughness <= kMirrorRoughness ? metallic : 0.0; }
    double glossyWeight() const { return roughness > kMirrorRoughness ? metallic : 0.0; }
    Vec3 diffuse() const { return base_color * ((1 - metallic) * (1 - transmission)); }
};

// One traceable mesh: its .ivm bytes (converted in process, or a mapped file) and its tracer, in mesh
// coordinates. Triangle materials: source triangle s (TSRC) has material material_of[range] where
// ranges are primitive ranges [first_source_triangle[i], first_source_triangle[i+1]).
struct Mesh {
    std::string name;
    std::vector<uint8_t> bytes;  // owned .ivm bytes (empty when `mapped` holds the file)
    OpenedIvm mapped;
    ivm_file file{};
    std::unique_ptr<Tracer> tracer;
    std::vector<uint32_t> first_source_triangle;  // per primitive, ascending, first is 0
    std::vector<uint32_t> primitive_material;     // per primitive: index into Scene::materials
    // glTF NORMAL, when a primitive has it: per source triangle its corners' positions (9, mesh
    // coordinates) and normals (9; zero where the primitive has no NORMAL). Empty when none has.
    std::vector<double> corner_positions, corner_normals;
    uint32_t materialOf(uint32_t source_triangle) const;
    // The interpolated vertex normal at mesh point p of a source triangle (unnormalised, mesh
    // coordinates), or false when the mesh has none there.
    bool vertexNormal(uint32_t source_triangle, Vec3 p, Vec3* normal) const;
};

struct Instance {
    uint32_t mesh = 0;
    Affine world_from_mesh, mesh_from_world;
    Vec3 lo, hi;  // world box
};

// KHR_lights_punctual, in world space. Intensity units as glTF: point/spot in candela (W/sr here),
// directional in lux (W/m^2).
struct PunctualLight {
    enum class Type { kPoint, kSpot, kDirectional } type = Type::kPoint;
    Vec3 position, direction{0, 0, -1};  // direction: where the light points (spot, directional)
    Vec3 intensity{1, 1, 1};             // colour * intensity
    double range = 0;                    // 0: infinite
    double inner_cone = 0, outer_cone = kPi / 4;
};

// An emissive triangle in world space: a polygonal area light of uniform radiance.
struct AreaTriangle {
    Vec3 v[3];
    Vec3 normal;  // unit, emitting side (both sides when double_sided)
    double area = 0;
    Vec3 radiance;
    bool double_sided = false;
};

struct SceneCamera {
    Vec3 eye{0, 0, 5}, target{0, 0, 0}, up{0, 1, 0};
    double yfov_deg = 45;
    bool given = false;  // from the file; otherwise the renderer frames the scene
};

struct Scene {
    std::string path;
    std::vector<Mesh> meshes;
    std::vector<Instance> instances;
    std::vector<Material> materials;  // index 0 is the default material
    std::vector<PunctualLight> lights;
    std::vector<AreaTriangle> area_lights;
    SceneCamera camera;
    std::unique_ptr<Environment> environment;  // null: black background, no environment lighting
    std::unique_ptr<Volume> volume;            // null: no participating medium (OpenVDB never touched)

    bool worldBounds(Vec3* lo, Vec3* hi) const;
};

// A traceable mesh from triangles in mesh coordinates: converts them in process (prepareMesh +
// serializeIvm), validates and builds the tracer. `first_source_triangle`/`primitive_material` as Mesh.
bool makeMesh(const std::string& name, const std::vector<double>& positions, const std::vector<uint32_t>& indices,
              Mesh* out, std::string* error);
// A traceable mesh from an existing .ivm file (fully validated).
bool openMesh(const std::string& path, Mesh* out, std::string* error);
// Adds an instance of scene->meshes[mesh] with its world box; false when the transform is singular.
bool addInstance(Scene* scene, uint32_t mesh, const Affine& world_from_mesh, std::string* error);

// glTF 2.0 (.gltf/.glb) or the JSON scene file (docs/scene-format.md), decided from the bytes.
bool loadScene(const std::string& path, Scene* scene, std::string* error);
bool loadGltfScene(const std::string& path, Scene* scene, std::string* error);

}  // namespace ivm::scene
