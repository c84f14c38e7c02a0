// glTF 2.0 scenes written by the tests themselves (no files from ../shared): quads, boxes, materials,
// KHR_lights_punctual lights, a camera, and the JSON scene file around them. Geometry goes into a
// .bin file beside the .gltf.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace ivm::test {

using Vec = std::array<double, 3>;

struct GltfMaterial {
    Vec base{0.8, 0.8, 0.8};
    double metallic = 0, roughness = 1;
    Vec emissive{0, 0, 0};
    double emissive_strength = 1;
    double transmission = 0, ior = 1.5;
    bool double_sided = false;
};

class SceneBuilder {
public:
    int material(const GltfMaterial& m);
    // A quad with corners c, c + a, c + a + b, c + b: front side along a x b.
    int quad(Vec c, Vec a, Vec b, int material);
    // The same quad with a glTF NORMAL per corner (in the corners' order; written as given).
    int quad(Vec c, Vec a, Vec b, int material, const std::array<Vec, 4>& normals);
    // An axis-aligned box (outward faces).
    int box(Vec lo, Vec hi, int material);
    // A node instancing `mesh`, with translation and uniform scale; returns the node index.
    int node(int mesh, Vec translation = {0, 0, 0}, double scale = 1);
    void camera(Vec eye, Vec target, Vec up, double yfov_deg);
    void pointLight(Vec position, Vec colour, double intensity);
    void directionalLight(Vec direction, Vec colour, double intensity);

    // Writes NAME.gltf and NAME.bin into `dir`; returns the .gltf path.
    std::string write(const std::string& dir, const std::string& name) const;

private:
    struct MeshData {
        std::vector<float> positions;
        std::vector<uint32_t> indices;
        int material;
        std::vector<float> normals;  // empty: no NORMAL attribute
    };
    std::vector<GltfMaterial> materials_;
    std::vector<MeshData> meshes_;
    struct Node {
        int mesh = -1, light = -1;
        bool camera = false;
        Vec t{0, 0, 0};
        double s = 1;
        std::array<double, 4> rotation{0, 0, 0, 1};
    };
    std::vector<Node> nodes_;
    struct Light {
        std::string type;
        Vec colour;
        double intensity;
    };
    std::vector<Light> lights_;
    double yfov_ = 0;
};

// The JSON scene file around a glTF file (paths relative to the scene file's directory); empty
// strings leave the entry out.
std::string writeSceneFile(const std::string& dir, const std::string& name, const std::string& gltf,
                           const std::string& environment, double env_intensity, const std::string& volume,
                           double density_scale);

}  // namespace ivm::test
