// The JSON scene file (docs/scene-format.md): a glTF scene plus what glTF has no word for, an
// environment map and an OpenVDB volume, and optionally a camera. loadScene decides between that and
// a plain glTF file from the bytes.
#include <fstream>
#include <iterator>

#include <nlohmann/json.hpp>

#include "import/gltf.h"
#include "scene.h"

namespace ivm::scene {
namespace {

std::string directoryOf(const std::string& path) {
    const size_t slash = path.find_last_of('/');
    return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}
std::string resolve(const std::string& dir, const std::string& name) { return !name.empty() && name[0] == '/' ? name : dir + name; }

bool vec3(const nlohmann::json& j, const char* key, Vec3* out, std::string* error) {
    if (!j.contains(key)) return true;
    const auto& v = j[key];
    if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number()) {
        *error = std::string("'") + key + "' must be an array of three numbers";
        return false;
    }
    *out = {v[0].get<double>(), v[1].get<double>(), v[2].get<double>()};
    return true;
}

bool number(const nlohmann::json& j, const char* key, double* out, std::string* error) {
    if (!j.contains(key)) return true;
    if (!j[key].is_number()) {
        *error = std::string("'") + key + "' must be a number";
        return false;
    }
    *out = j[key].get<double>();
    return true;
}

bool loadSceneFile(const std::string& path, const std::string& text, Scene* scene, std::string* error) {
    nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_discarded() || !j.is_object()) {
        *error = "the scene file is not a JSON object";
        return false;
    }
    static const char* const kKeys[] = {"gltf", "environment", "volume", "camera"};
    for (auto it = j.begin(); it != j.end(); ++it) {
        bool known = false;
        for (const char* k : kKeys) known = known || it.key() == k;
        if (!known) {
            *error = "unknown key '" + it.key() + "' in the scene file (see docs/scene-format.md)";
            return false;
        }
    }
    if (!j.contains("gltf") || !j["gltf"].is_string()) {
        *error = "the scene file needs \"gltf\": the glTF file with the geometry";
        return false;
    }
    const std::string dir = directoryOf(path);
    const std::string gltf = resolve(dir, j["gltf"].get<std::string>());
    if (!loadGltfScene(gltf, scene, error)) {
        *error = gltf + ": " + *error;
        return false;
    }
    scene->path = path;
    if (j.contains("camera")) {
        const auto& c = j["camera"];
        SceneCamera cam;
        if (!c.is_object() || !vec3(c, "eye", &cam.eye, error) || !vec3(c, "target", &cam.target, error) ||
            !vec3(c, "up", &cam.up, error) || !number(c, "yfov_deg", &cam.yfov_deg, error)) {
            *error = "camera: " + (error->empty() ? std::string("must be an object") : *error);
            return false;
        }
        cam.given = true;
        scene->camera = cam;
    }
    if (j.contains("environment")) {
        const auto& e = j["environment"];
        if (!e.is_object() || !e.contains("file") || !e["file"].is_string()) {
            *error = "environment: needs \"file\" (a Radiance .hdr or OpenEXR latitude-longitude map)";
            return false;
        }
        double intensity = 1;
        if (!number(e, "intensity", &intensity, error) || !(intensity >= 0)) {
            *error = "environment: 'intensity' must be a number >= 0";
            return false;
        }
        const std::string file = resolve(dir, e["file"].get<std::string>());
        FloatImage image;
        if (!loadEnvironmentImage(file, &image, error)) {
            *error = file + ": " + *error;
            return false;
        }
        for (float& f : image.rgb) f = float(f * intensity);
        scene->environment = std::make_unique<Environment>(std::move(image));
    }
    if (j.contains("volume")) {
        const auto& v = j["volume"];
        if (!v.is_object() || !v.contains("file") || !v["file"].is_string()) {
            *error = "volume: needs \"file\" (an OpenVDB .vdb file with a float density grid)";
            return false;
        }
        double scale = 1;
        Vec3 albedo{0.8, 0.8, 0.8};
        if (!number(v, "density_scale", &scale, error) || !vec3(v, "albedo", &albedo, error) || !(scale >= 0)) {
            *error = "volume: " + (error->empty() ? std::string("'density_scale' must be >= 0") : *error);
            return false;
        }
        const std::string grid = v.contains("grid") && v["grid"].is_string() ? v["grid"].get<std::string>() : "";
        const std::string file = resolve(dir, v["file"].get<std::string>());
        scene->volume = Volume::load(file, grid, scale, albedo, error);
        if (!scene->volume) {
            *error = file + ": " + *error;
            return false;
        }
    }
    return true;
}

}  // namespace

bool loadScene(const std::string& path, Scene* scene, std::string* error) {
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        *error = "cannot read the scene";
        return false;
    }
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const auto* bytes = reinterpret_cast<const uint8_t*>(text.data());
    if (looksLikeGlb(bytes, text.size()) || looksLikeGltf(bytes, text.size())) return loadGltfScene(path, scene, error);
    return loadSceneFile(path, text, scene, error);
}

}  // namespace ivm::scene
