// The scene renderer (see renderer.h): a small top level over instances on top of ivm::Tracer, and a
// path of specular bounces per pixel sample with direct lighting at every diffuse point.
#include "renderer.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <limits>
#include <mutex>

#include <nlohmann/json.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "diagnostics.h"
#include "brdf.h"
#include "lights.h"

namespace ivm::scene {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
enum Effect { kPrimary, kShadow, kAreaLight, kEnvironment, kReflection, kGlossy, kRefraction, kAo, kVolume, kEffectCount };
const char* const kEffectNames[kEffectCount] = {"primary",    "shadow", "area_light", "environment",       "reflection",
                                                "glossy",     "refraction", "ambient_occlusion", "volume"};

struct Counters {
    uint64_t rays[kEffectCount] = {};
    uint64_t lookups = 0;
};

struct WorldHit {
    double t = kInf;
    Vec3 normal;  // unit, world, the emitting/front side ((v1-v0)x(v2-v0) of the world triangle)
    Vec3 shading;  // unit, world: the interpolated glTF NORMAL, else `normal`
    uint32_t material = 0;
    bool valid = false;
};

// The top level: every instance whose world box the ray meets is traced in its mesh's frame, with
// the ray moved there by the inverse transform. The transform is affine, so the ray parameter t is
// the same in both frames and one tfar shrinks across instances.
class World {
public:
    explicit World(const Scene& scene) : scene_(scene) {}

    WorldHit intersect(Vec3 o, Vec3 d, double tnear, double tfar) const {
        WorldHit best;
        best.t = tfar;
        for (const Instance& inst : scene_.instances) {
            if (!boxHit(inst, o, d, tnear, best.t)) continue;
            const Ray ray = meshRay(inst, o, d, tnear, best.t);
            const Mesh& mesh = scene_.meshes[inst.mesh];
            const Hit hit = mesh.tracer->intersect(ray);
            if (!hit.valid() || !(hit.t < best.t)) continue;
            best.t = hit.t;
            best.valid = true;
            best.normal = normalized(inst.mesh_from_world.transposeVector({hit.normal[0], hit.normal[1], hit.normal[2]}));
            best.material = mesh.materialOf(hit.source_triangle);
            best.shading = best.normal;
            Vec3 vn;
            if (mesh.vertexNormal(hit.source_triangle, ray_point(ray, hit.t), &vn))
                best.shading = normalized(inst.mesh_from_world.transposeVector(vn));
        }
        return best;
    }
    bool occluded(Vec3 o, Vec3 d, double tnear, double tfar) const {
        for (const Instance& inst : scene_.instances) {
            if (!boxHit(inst, o, d, tnear, tfar)) continue;
            if (scene_.meshes[inst.mesh].tracer->occluded(meshRay(inst, o, d, tnear, tfar))) return true;
        }
        return false;
    }

private:
    static Vec3 ray_point(const Ray& r, double t) {
        return Vec3{r.origin[0], r.origin[1], r.origin[2]} + Vec3{r.dir[0], r.dir[1], r.dir[2]} * t;
    }
    static Ray meshRay(const Instance& inst, Vec3 o, Vec3 d, double tnear, double tfar) {
        const Vec3 mo = inst.mesh_from_world.point(o), md = inst.mesh_from_world.vector(d);
        Ray r;
        for (int k = 0; k < 3; ++k) {
            r.origin[k] = mo[k];
            r.dir[k] = md[k];
        }
        r.tnear = tnear;
        r.tfar = tfar;
        return r;
    }
    static bool boxHit(const Instance& inst, Vec3 o, Vec3 d, double t0, double t1) {
        for (int k = 0; k < 3; ++k) {
            const double inv = 1.0 / d[k];
            double a = (inst.lo[k] - o[k]) * inv, b = (inst.hi[k] - o[k]) * inv;
            if (std::isnan(a) || std::isnan(b)) {
                if (o[k] < inst.lo[k] || o[k] > inst.hi[k]) return false;
                continue;
            }
            if (a > b) std::swap(a, b);
            t0 = std::max(t0, a);
            t1 = std::min(t1, b * (1 + 1e-12));
            if (t0 > t1) return false;
        }
        return true;
    }
    const Scene& scene_;
};

class PixelRenderer {
public:
    PixelRenderer(const Scene& scene, const RenderOptions& o, const std::map<std::string, EffectStats>& effects)
        : scene_(scene), o_(o), world_(scene), area_(scene.area_lights) {
        camera_ = cameraFor(scene, o);
        Vec3 lo{-1, -1, -1}, hi{1, 1, 1};
        scene.worldBounds(&lo, &hi);
        diagonal_ = std::max(1e-30, length(hi - lo));
        epsilon_ = 1e-5 * diagonal_ + 1e-6 * std::max(maxComponent({std::fabs(lo.x), std::fabs(lo.y), std::fabs(lo.z)}),
                                                      maxComponent({std::fabs(hi.x), std::fabs(hi.y), std::fabs(hi.z)}));
        ao_distance_ = o.ao_distance > 0 ? o.ao_distance : 0.1 * diagonal_;
        use_shadow_ = effects.at("shadow").ran;
        use_area_ = effects.at("area_light").ran;
        use_env_ = effects.at("environment").ran;
        use_ao_ = effects.at("ambient_occlusion").ran;
        use_volume_ = effects.at("volume").ran;
        use_glossy_bounce_ = effects.at("glossy").ran && o.max_depth > 0;
    }

    // The pixel's value; with `moments` (the combined estimator with an area light) the area light's
    // part is its correlated estimate mean(h - d), and *moments gets what pooledCorrection needs to
    // turn it into the combination once the neighbours are rendered too.
    Vec3 pixel(uint32_t x, uint32_t y, Counters* c, PixelMoments* moments) const {
        const uint64_t pixel_id = uint64_t(y) * o_.width + x;
        Vec3 other;
        area_samples_.clear();
        env_samples_.clear();
        env_samples_.beta_applied = true;
        for (uint32_t s = 0; s < o_.samples; ++s) {
            Rng rng(o_.seed, pixel_id, s, 0);
            double jx = 0.5, jy = 0.5;
            if (o_.jitter) {
                jx = rng.next();
                jy = rng.next();
            }
            other += path(camera_.eye, cameraRay(camera_, o_, x + jx, y + jy), pixel_id, s, rng, c);
        }
        const double inv = 1.0 / o_.samples;
        Vec3 area;
        if (moments) {
            *moments = momentsOf(area_samples_);
            area = estimate(area_samples_, Estimator::kCorrelated, o_.samples);
        } else {
            area = estimate(area_samples_, o_.estimator, o_.samples);
        }
        return other * inv + area + estimate(env_samples_, o_.estimator, o_.samples);
    }

private:
    // Random numbers of light sample `s` of kind `kind`: the same for every pixel when sampling is
    // dependent, the pixel's own otherwise.
    Rng lightRng(uint64_t pixel_id, uint32_t s, uint64_t kind, uint32_t bounce) const {
        return o_.dependent ? Rng(o_.seed, ~uint64_t(0), s, kind * 64 + bounce) : Rng(o_.seed, pixel_id, s, kind * 64 + bounce + 1);
    }

    bool visible(Vec3 x, Vec3 dir, double distance, Effect effect, Rng& rng, Counters* c) const {
        ++c->rays[effect];
        // Stop short of the sampled light point by 1e-4 relative: the tracer's float32 records give t to
        // about 4e-6 relative (docs/tracer.md), and the light's own triangle must not shadow itself.
        const double tfar = std::isinf(distance) ? kInf : distance * (1 - 1e-4) - epsilon_;
        if (world_.occluded(x, dir, 0, tfar)) return false;
        if (use_volume_) {
            ++c->rays[kVolume];
            if (!scene_.volume->transmits(x, dir, 0, tfar, rng, &c->lookups)) return false;
        }
        return true;
    }

    // Light arriving at a point of the medium, times the isotropic phase function 1 / (4 pi).
    Vec3 inScatter(Vec3 p, uint64_t pixel_id, uint32_t s, uint32_t bounce, Rng& rng, Counters* c) const {
        Vec3 l;
        if (use_shadow_)
            for (const PunctualLight& light : scene_.lights) {
                Vec3 to;
                double dist;
                const Vec3 i = punctualIntensity(light, p, &to, &dist);
                if (maxComponent(i) <= 0 || !visible(p, to, dist, kShadow, rng, c)) continue;
                l += std::isinf(dist) ? i : i * (1.0 / (dist * dist));
            }
        if (use_area_) {
            Rng lr = lightRng(pixel_id, s, 1, bounce);
            const double u0 = lr.next(), u1 = lr.next(), u2 = lr.next();
            const AreaSample a = area_.sampleFromPoint(p, u0, u1, u2);
            if (maxComponent(a.contribution) > 0 && visible(p, a.dir, a.distance, kAreaLight, rng, c)) l += a.contribution;
        }
        if (use_env_) {
            Rng lr = lightRng(pixel_id, s, 2, bounce);
            const double u1 = lr.next(), u2 = lr.next();
            double pdf = 0;
            const Vec3 dir = scene_.environment->sample(u1, u2, &pdf);
            if (pdf > 0 && visible(p, dir, kInf, kEnvironment, rng, c)) l += scene_.environment->radiance(dir) * (1.0 / pdf);
        }
        return l * (1.0 / (4 * kPi));
    }

    Vec3 path(Vec3 o, Vec3 d, uint64_t pixel_id, uint32_t s, Rng& rng, Counters* c) const {
        Vec3 radiance, throughput{1, 1, 1};
        Effect effect = kPrimary;
        // After a glossy bounce the next segment gathers only indirect light: the emitters and the
        // environment it could meet were already light-sampled at the glossy point (shadeGlossy).
        bool after_glossy = false, glossy_bounced = false;
        for (uint32_t bounce = 0; bounce <= o_.max_depth; ++bounce) {
            ++c->rays[effect];
            const WorldHit hit = world_.intersect(o, d, 0, kInf);
            if (use_volume_) {
                ++c->rays[kVolume];
                const double t = scene_.volume->sampleCollision(o, d, 0, hit.t, rng, &c->lookups);
                if (t < hit.t) {
                    radiance += throughput * scene_.volume->albedo() * inScatter(o + d * t, pixel_id, s, bounce, rng, c);
                    break;
                }
            }
            if (!hit.valid) {
                if (use_env_ && !after_glossy) radiance += throughput * scene_.environment->radiance(d);
                break;
            }
            const Material& m = scene_.materials[hit.material];
            const bool front = dot(hit.normal, d) < 0;
            const Vec3 n = front ? hit.normal : -hit.normal;  // facing the ray: offsets and visibility
            // Shading (lights, lobes, reflection) uses the vertex normal, turned to the ray's side.
            const Vec3 ns = front ? hit.shading : -hit.shading;
            if (m.emissive() && (front || m.double_sided) && !after_glossy) radiance += throughput * m.emission;
            after_glossy = false;
            const Vec3 p = o + d * hit.t;
            const Vec3 x = p + n * epsilon_;
            const Vec3 diffuse = m.diffuse();
            if (maxComponent(diffuse) > 0) shadeDiffuse(p, x, ns, throughput * diffuse * (1.0 / kPi), pixel_id, s, bounce, rng, c, &radiance);

            const double wg = m.glossyWeight(), alpha = ggx::alphaOf(m.roughness);
            if (wg > 0) shadeGlossy(p, x, ns, -d, throughput * wg, m.base_color, alpha, pixel_id, s, bounce, rng, c, &radiance);

            // One glossy bounce per path (for what the rough metal reflects besides the lights).
            const double wgb = use_glossy_bounce_ && !glossy_bounced ? wg : 0.0;
            const double wm = m.mirrorWeight(), wt = (1 - m.metallic) * m.transmission;
            const double total = wm + wgb + wt;
            if (total <= 0) break;
            const double pick = rng.next() * total;
            if (pick >= wm && pick < wm + wgb) {
                const Vec3 v = -d, l = ggx::sampleDirection(ns, v, alpha, rng.next(), rng.next());
                const double n_dot_l = dot(ns, l);
                if (n_dot_l <= 0) break;  // reflected below the surface: f is zero there
                // f cos / pdf of visible-normal sampling: F * G2 / G1(v) (brdf.h).
                const Vec3 h = normalized(v + l);
                const double n_dot_v = dot(ns, v);
                const double g2_over_g1 =
                    ggx::visibility(n_dot_l, n_dot_v, alpha) * 4 * n_dot_l * n_dot_v / ggx::smithG1(n_dot_v, alpha);
                throughput = throughput * ggx::schlick(m.base_color, dot(v, h)) * (g2_over_g1 * total);
                effect = kGlossy;
                glossy_bounced = after_glossy = true;
                o = x;
                d = l;
                continue;
            }
            throughput = throughput * m.base_color * total;
            const Vec3 reflected = d + ns * (2 * -dot(d, ns));
            const double cos_i = -dot(d, n);
            if (pick < wm) {
                effect = kReflection;
                o = x;
                d = normalized(reflected);
                continue;
            }
            // Smooth dielectric: exact Fresnel reflectance picks reflection or refraction.
            effect = kRefraction;
            const double eta = front ? 1.0 / m.ior : m.ior;
            const double sin2_t = eta * eta * std::max(0.0, 1 - cos_i * cos_i);
            double fresnel = 1;
            double cos_t = 0;
            if (sin2_t < 1) {
                cos_t = std::sqrt(1 - sin2_t);
                const double rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
                const double rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
                fresnel = 0.5 * (rs * rs + rp * rp);
            }
            if (rng.next() < fresnel) {
                o = x;
                d = normalized(d + n * (2 * cos_i));
            } else {
                o = p - n * epsilon_;
                d = normalized(d * eta + n * (eta * cos_i - cos_t));
            }
        }
        return radiance;
    }

    // Direct light at a diffuse surface point p (normal n facing the viewer); shadow rays start from
    // x, p lifted off the surface by epsilon; w = throughput * albedo / pi. The light terms are
    // evaluated at p itself, so that the analytic references of the tests hold at the hit point.
    void shadeDiffuse(Vec3 p, Vec3 x, Vec3 n, Vec3 w, uint64_t pixel_id, uint32_t s, uint32_t bounce, Rng& rng, Counters* c,
                      Vec3* radiance) const {
        if (use_shadow_)
            addPunctualLights(p, x, n, w, [](const Vec3&) { return Vec3{1, 1, 1}; }, rng, c, radiance);
        if (use_area_) {
            Rng lr = lightRng(pixel_id, s, 1, bounce);
            const double u0 = lr.next(), u1 = lr.next(), u2 = lr.next();
            const AreaSample a = area_.sample(p, n, u0, u1, u2);
            const Vec3 analytic = area_.irradiance(p, n);
            Vec3 h;
            if (maxComponent(a.contribution) > 0 && visible(x, a.dir, a.distance, kAreaLight, rng, c)) h = a.contribution;
            area_samples_.add(w * h, w * (a.contribution - analytic), s);
        }
        if (use_env_) {
            Rng lr = lightRng(pixel_id, s, 2, bounce);
            const double u1 = lr.next(), u2 = lr.next();
            double pdf = 0;
            const Environment& env = *scene_.environment;
            const Vec3 dir = env.sample(u1, u2, &pdf);
            const double cos_x = dot(n, dir);
            Vec3 f, g;
            if (cos_x > 0 && pdf > 0) {
                f = env.radiance(dir) * (cos_x / pdf);
                g = env.approxRadiance(dir, n) * (cos_x / pdf);
            }
            Vec3 h;
            if (maxComponent(f) > 0 && visible(x, dir, kInf, kEnvironment, rng, c)) h = f;
            // The combined estimator's beta for this normal, tabulated with the map (environment.h):
            // applied here, per sample, since it depends on the shading point only.
            // The last normal's beta is kept: consecutive samples mostly share it (a flat surface).
            if (o_.estimator == Estimator::kCombined && !(n.x == beta_normal_.x && n.y == beta_normal_.y && n.z == beta_normal_.z)) {
                beta_normal_ = n;
                beta_of_normal_ = env.combinedBeta(n);
            }
            const Vec3 beta = o_.estimator == Estimator::kCombined ? beta_of_normal_ : Vec3{1, 1, 1};
            env_samples_.add(w * h, beta * w * (g - env.approxIrradiance(n)), s);
        }
        if (use_ao_) {
            // Cosine-weighted directions: the unoccluded fraction times the ambient radiance is the
            // irradiance over pi, so the outgoing radiance is albedo * ao_radiance * fraction.
            Vec3 t, b;
            basisAround(n, &t, &b);
            uint32_t open = 0;
            for (uint32_t k = 0; k < o_.ao_samples; ++k) {
                const double r = std::sqrt(rng.next()), phi = 2 * kPi * rng.next();
                const Vec3 dir = normalized(t * (r * std::cos(phi)) + b * (r * std::sin(phi)) + n * std::sqrt(std::max(0.0, 1 - r * r)));
                ++c->rays[kAo];
                if (!world_.occluded(x, dir, 0, ao_distance_)) ++open;
            }
            *radiance += w * (kPi * o_.ao_radiance * open / o_.ao_samples);
        }
    }

    // The point, spot and directional lights at p (x: p offset for the shadow rays), each through
    // brdf(to) (the cosine lobe's is 1: its albedo / pi is in w) and one shadow ray where both the light
    // and the lobe are non-zero.
    template <class Brdf>
    void addPunctualLights(Vec3 p, Vec3 x, Vec3 n, Vec3 w, Brdf brdf, Rng& rng, Counters* c, Vec3* radiance) const {
        for (const PunctualLight& light : scene_.lights) {
            Vec3 to;
            double dist;
            const Vec3 i = punctualIntensity(light, p, &to, &dist);
            const double cos_x = dot(n, to);
            if (cos_x <= 0 || maxComponent(i) <= 0) continue;
            const Vec3 f = brdf(to);
            if (maxComponent(f) <= 0 || !visible(x, to, dist, kShadow, rng, c)) continue;
            *radiance += w * f * i * (std::isinf(dist) ? cos_x : cos_x / (dist * dist));
        }
    }

    // Direct light reflected by the GGX lobe at p towards v (w = throughput * metallic weight): every
    // light kind light-sampled with its own stream (kinds 3 and 4, so the diffuse terms' numbers do
    // not change), by plain importance sampling: the combined estimator's closed forms are for the
    // cosine lobe only. Visibility rays count under the light's own effect.
    void shadeGlossy(Vec3 p, Vec3 x, Vec3 n, Vec3 v, Vec3 w, Vec3 f0, double alpha, uint64_t pixel_id, uint32_t s,
                     uint32_t bounce, Rng& rng, Counters* c, Vec3* radiance) const {
        if (use_shadow_)
            addPunctualLights(p, x, n, w, [&](const Vec3& to) { return ggx::evaluate(n, v, to, f0, alpha); }, rng, c, radiance);
        if (use_area_) {
            Rng lr = lightRng(pixel_id, s, 3, bounce);
            const double u0 = lr.next(), u1 = lr.next(), u2 = lr.next();
            const AreaSample a = area_.sample(p, n, u0, u1, u2);
            if (maxComponent(a.contribution) > 0) {
                const Vec3 f = ggx::evaluate(n, v, a.dir, f0, alpha);
                if (maxComponent(f) > 0 && visible(x, a.dir, a.distance, kAreaLight, rng, c)) *radiance += w * f * a.contribution;
            }
        }
        if (use_env_) {
            Rng lr = lightRng(pixel_id, s, 4, bounce);
            const double u1 = lr.next(), u2 = lr.next();
            double pdf = 0;
            const Environment& env = *scene_.environment;
            const Vec3 dir = env.sample(u1, u2, &pdf);
            const double cos_x = dot(n, dir);
            if (cos_x > 0 && pdf > 0) {
                const Vec3 f = ggx::evaluate(n, v, dir, f0, alpha);
                if (maxComponent(f) > 0 && visible(x, dir, kInf, kEnvironment, rng, c))
                    *radiance += w * f * env.radiance(dir) * (cos_x / pdf);
            }
        }
    }

    const Scene& scene_;
    const RenderOptions& o_;
    World world_;
    AreaLights area_;
    SceneCamera camera_;
    double diagonal_ = 1, epsilon_ = 0, ao_distance_ = 0;
    bool use_shadow_ = false, use_area_ = false, use_env_ = false, use_ao_ = false, use_volume_ = false;
    bool use_glossy_bounce_ = false;
    // Per pixel scratch; one PixelRenderer per tile, so never shared between threads.
    mutable LightSamples area_samples_, env_samples_;
    // Environment::combinedBeta of the last shading normal (a zero vector is never a normal).
    mutable Vec3 beta_normal_, beta_of_normal_;
};

}  // namespace

Vec3 cameraRay(const SceneCamera& c, const RenderOptions& o, double x, double y) {
    const Vec3 f = normalized(c.target - c.eye), r = normalized(cross(f, c.up)), u = cross(r, f);
    const double tan_half = std::tan(0.5 * c.yfov_deg * kPi / 180), aspect = double(o.width) / o.height;
    const double px = (2.0 * x / o.width - 1.0) * tan_half * aspect;
    const double py = (1.0 - 2.0 * y / o.height) * tan_half;
    return normalized((f + r * px) + u * py);
}

SceneCamera cameraFor(const Scene& scene, const RenderOptions& o) {
    if (scene.camera.given) return scene.camera;
    SceneCamera c = scene.camera;
    Vec3 lo{-1, -1, -1}, hi{1, 1, 1};
    scene.worldBounds(&lo, &hi);
    c.target = (lo + hi) * 0.5;
    const double radius = std::max(1e-9, 0.5 * length(hi - lo));
    const double half = 0.5 * c.yfov_deg * kPi / 180 * std::min(1.0, double(o.width) / o.height);
    c.eye = c.target + normalized({0.55, 0.45, 1.0}) * (1.1 * radius / std::sin(half));
    c.up = {0, 1, 0};
    return c;
}

std::map<std::string, EffectStats> selectEffects(const Scene& scene, const RenderOptions& o) {
    std::map<std::string, EffectStats> e;
    for (const char* name : kEffectNames) e[name] = EffectStats();
    e["primary"].ran = true;
    e["shadow"].ran = !scene.lights.empty();
    e["area_light"].ran = !scene.area_lights.empty();
    e["environment"].ran = scene.environment != nullptr;
    e["ambient_occlusion"].ran = o.ao;
    e["volume"].ran = scene.volume != nullptr;
    // Specular rays only for materials that instances actually use.
    for (const Instance& inst : scene.instances)
        for (uint32_t mi : scene.meshes[inst.mesh].primitive_material) {
            const Material& m = scene.materials[mi];
            if (m.mirrorWeight() > 0) e["reflection"].ran = true;
            if (m.glossyWeight() > 0) e["glossy"].ran = true;
            if ((1 - m.metallic) * m.transmission > 0) e["refraction"].ran = true;
        }
    if (scene.meshes.size() && scene.instances.empty()) e["primary"].ran = true;
    return e;
}

FloatImage renderScene(const Scene& scene, const RenderOptions& o, RenderStats* stats) {
    FloatImage img;
    img.width = o.width;
    img.height = o.height;
    img.rgb.assign(3ull * o.width * o.height, 0.0f);
    const std::map<std::string, EffectStats> effects = selectEffects(scene, o);
    if (!o.width || !o.height || !o.samples) return img;
    const uint64_t vdb_before = openvdbAccessCount();
    constexpr uint32_t kTile = 16;
    const uint32_t tiles_x = (o.width + kTile - 1) / kTile, tiles_y = (o.height + kTile - 1) / kTile;
    std::vector<Counters> tile_counters(size_t(tiles_x) * tiles_y);
    // The combined estimator's area-light beta is pooled over each pixel's neighbours
    // (estimator.h): a second pass, after every pixel's moments exist.
    const bool pooled = o.estimator == Estimator::kCombined && effects.at("area_light").ran;
    std::vector<PixelMoments> moments(pooled ? size_t(o.width) * o.height : 0);
    // The first pass's values in double until the correction is added (one rounding to float, as
    // without pooling: an unoccluded area light stays exactly Lambert's formula).
    std::vector<Vec3> first_pass(pooled ? size_t(o.width) * o.height : 0);
    std::atomic<uint32_t> done{0};
    std::mutex progress_lock;
    const auto start = std::chrono::steady_clock::now();
    tbb::task_arena arena(o.threads ? int(o.threads) : tbb::task_arena::automatic);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<uint32_t>(0, tiles_x * tiles_y, 1), [&](const tbb::blocked_range<uint32_t>& r) {
            PixelRenderer renderer(scene, o, effects);
            for (uint32_t tile = r.begin(); tile != r.end(); ++tile) {
                const uint32_t x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
                for (uint32_t y = y0; y < std::min(o.height, y0 + kTile); ++y)
                    for (uint32_t x = x0; x < std::min(o.width, x0 + kTile); ++x) {
                        const size_t i = size_t(y) * o.width + x;
                        const Vec3 v = renderer.pixel(x, y, &tile_counters[tile], pooled ? &moments[i] : nullptr);
                        if (pooled) {
                            first_pass[i] = v;
                            continue;
                        }
                        float* px = &img.rgb[3 * (size_t(y) * o.width + x)];
                        for (int k = 0; k < 3; ++k) px[k] = float(v[k]);
                    }
                const uint32_t n = ++done;
                if (o.progress) {
                    std::lock_guard<std::mutex> lock(progress_lock);
                    o.progress(double(n) / (tiles_x * tiles_y));
                }
            }
        });
        if (pooled)
            tbb::parallel_for(tbb::blocked_range<uint32_t>(0, o.height), [&](const tbb::blocked_range<uint32_t>& r) {
                for (uint32_t y = r.begin(); y != r.end(); ++y)
                    for (uint32_t x = 0; x < o.width; ++x) {
                        const size_t i = size_t(y) * o.width + x;
                        const Vec3 v = first_pass[i] + pooledCorrection(moments, o.width, o.height, x, y, o.dependent, o.samples);
                        for (int k = 0; k < 3; ++k) img.rgb[3 * i + k] = float(v[k]);
                    }
            });
    });
    const auto end = std::chrono::steady_clock::now();
    if (stats) {
        stats->effects = effects;
        stats->density_lookups = 0;
        for (const Counters& c : tile_counters) {
            for (int k = 0; k < kEffectCount; ++k) stats->effects[kEffectNames[k]].rays += c.rays[k];
            stats->density_lookups += c.lookups;
        }
        stats->openvdb_calls = openvdbAccessCount() - vdb_before;
        stats->seconds = std::chrono::duration<double>(end - start).count();
    }
    return img;
}

std::string RenderStats::json(const RenderOptions& o, const std::string& scene_path) const {
    nlohmann::ordered_json j;
    j["generator"] = generatorName();
    j["scene"] = scene_path;
    j["width"] = o.width;
    j["height"] = o.height;
    j["samples"] = o.samples;
    j["seed"] = o.seed;
    j["estimator"] = estimatorName(o.estimator);
    j["light_sampling"] = o.dependent ? "dependent" : "independent";
    j["seconds"] = seconds;
    nlohmann::ordered_json e = nlohmann::ordered_json::object();
    for (const auto& [name, s] : effects) {
        e[name] = {{"ran", s.ran}, {"rays", s.rays}};
        if (name == "volume") {
            e[name]["density_lookups"] = density_lookups;
            e[name]["openvdb_calls"] = openvdb_calls;
        }
    }
    j["effects"] = e;
    uint64_t total = 0;
    for (const auto& [name, s] : effects) total += s.rays;
    j["rays"] = total;
    return j.dump(2) + "\n";
}

}  // namespace ivm::scene
