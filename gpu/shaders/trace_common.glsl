// What the trace kernels share: the ray layout the host writes, and the slab test of the CPU tracer.
#ifndef IVM_TRACE_COMMON_GLSL
#define IVM_TRACE_COMMON_GLSL

// gpu/vulkan_tracer.cpp: GpuRay (64 bytes).
struct GpuRay {
    dvec4 origin;  // mesh frame, float64 (w unused)
    vec3 dir;      // float32(dir)
    float tnear;   // float32, rounded to nearest
    float tfar;    // float32, rounded down
    uint valid;    // 0: the ray hits nothing by definition (non-finite, tnear >= tfar)
    uint pad0, pad1;
};

const uint kNoHit = 0xFFFFFFFFu;

// gpu/vulkan_tracer.h VulkanTracer::Raw (24 bytes, std430): the world ray parameter in float64 (the
// CPU's t0 + t_local), the weights of vertices 1 and 2, the file slot or kNoHit.
struct GpuHit {
    double t;
    float u, v;
    uint slot, pad;
};

// The CPU's cluster entry (tracer/traverse.h enterCluster), the same float64 operations in the same
// order, uncontracted: rel = o_m - origin, t0 = -(rel . d) / (d . d) (0 for a zero direction or an
// overflow), o_c = float32(rel + t0 d). A hit at t_local in the cluster frame is at t0 + t_local.
void enterCluster(dvec3 om, vec3 d, dvec3 origin, out double t0, out vec3 o) {
    precise const dvec3 rel = om - origin;
    const dvec3 dd3 = dvec3(d);
    precise double rd = 0.0lf;
    rd = rd + rel.x * dd3.x;
    rd = rd + rel.y * dd3.y;
    rd = rd + rel.z * dd3.z;
    precise double dd = 0.0lf;
    dd = dd + dd3.x * dd3.x;
    dd = dd + dd3.y * dd3.y;
    dd = dd + dd3.z * dd3.z;
    precise double t = dd > 0.0lf ? -rd / dd : 0.0lf;
    if (isnan(t) || isinf(t)) t = 0.0lf;
    t0 = t;
    precise const dvec3 moved = rel + t * dd3;
    o = vec3(moved);
}

// Robust slab tests as on the CPU (Ize 2013): exit distances grow by 2 gamma(3) of their magnitude,
// so that rounding in (bound - o) * inv can never cull a box the exact ray enters.
const float kRobust = 2.0 * (3.0 * 5.9604644775390625e-8 / (1.0 - 3.0 * 5.9604644775390625e-8));
const double kRobustD = 2.0lf * (3.0lf * 1.1102230246251565e-16lf / (1.0lf - 3.0lf * 1.1102230246251565e-16lf));

// Whether the ray enters [lo, hi] within [tnear, tfar]; `entry` is where (clipped to tnear).
bool slab(vec3 o, vec3 inv, vec3 lo, vec3 hi, float tnear, float tfar, out float entry) {
    const vec3 t0 = (lo - o) * inv, t1 = (hi - o) * inv;
    const vec3 tmin = min(t0, t1), tmax = max(t0, t1);
    const vec3 exit = tmax + abs(tmax) * kRobust;
    entry = max(tnear, max(tmin.x, max(tmin.y, tmin.z)));
    const float leave = min(tfar, min(exit.x, min(exit.y, exit.z)));
    return entry <= leave;
}

// slab() with the box grown by a pad folded into the ray origin, as the CPU's bottom-level node test
// (tracer/traverse.h): the lo planes are measured from o_lo = o + pad rounded up, the hi planes from
// o_hi = o - pad rounded down, whatever the sign of d (the CPU's near/far choice picks the same).
bool slabPadded(vec3 o_lo, vec3 o_hi, vec3 inv, vec3 lo, vec3 hi, float tnear, float tfar, out float entry) {
    precise const vec3 t0 = (lo - o_lo) * inv, t1 = (hi - o_hi) * inv;
    const vec3 tmin = min(t0, t1), tmax = max(t0, t1);
    precise const vec3 exit = tmax + abs(tmax) * kRobust;
    entry = max(tnear, max(tmin.x, max(tmin.y, tmin.z)));
    const float leave = min(tfar, min(exit.x, min(exit.y, exit.z)));
    return entry <= leave;
}

// The float32 next to f towards +inf (the CPU's std::nextafter(f, INFINITY) for finite f).
float nextUpF(float f) {
    if (isinf(f) && f > 0.0) return f;
    if (f == 0.0) return uintBitsToFloat(1u);
    return uintBitsToFloat(f > 0.0 ? floatBitsToUint(f) + 1u : floatBitsToUint(f) - 1u);
}
// x in float32, rounded towards +inf (up) or -inf (!up): tracer/trace_data.h roundUp / roundDown. Exact
// whatever rounding mode the double-to-float conversion uses.
float roundTowardsF(double x, bool up) {
    const float f = float(x);
    if (up && double(f) < x) return nextUpF(f);
    if (!up && double(f) > x) return -nextUpF(-f);
    return f;
}

bool slabD(dvec3 o, dvec3 inv, dvec3 lo, dvec3 hi, double tnear, double tfar, out double entry) {
    const dvec3 t0 = (lo - o) * inv, t1 = (hi - o) * inv;
    const dvec3 tmin = min(t0, t1), tmax = max(t0, t1);
    const dvec3 exit = tmax + abs(tmax) * kRobustD;
    entry = max(tnear, max(tmin.x, max(tmin.y, tmin.z)));
    const double leave = min(tfar, min(exit.x, min(exit.y, exit.z)));
    return entry <= leave;
}

// a * b + c rounded once to float32, as the CPU's std::fma / fmsub (the ahead node test, tracer/
// trace_data.h NodeRay): GLSL's fma may be a multiply and an add, so it is built from float64, whose
// add and multiply Vulkan rounds correctly. a * b is exact in float64; s = p + c rounded, e its exact
// error (TwoSum); s rounded to odd (stepped towards the exact value and its last bit set when e != 0)
// then to float32 is the float32 rounding of p + c (53 >= 24 + 2 bits). An infinite c gives its
// infinity (the CPU's fma of finite planes and factors does too).
float fmaExact(float a, float b, float c) {
    precise const double p = double(a) * double(b);
    precise const double s = p + double(c);
    if (isinf(s)) return float(s);
    precise const double bv = s - p;
    precise const double e = (p - (s - bv)) + (double(c) - bv);
    if (e == 0.0lf) return float(s);
    uvec2 w = unpackDouble2x32(s);  // (low, high) words
    if ((w.x & 1u) == 0u) {
        // s is even: the odd double on the exact value's side of s. Towards zero when e and s have
        // opposite signs (magnitude bits - 1), else away (+ 1); s is not 0 here (e != 0 needs s != 0).
        const bool away = (e > 0.0lf) == (s > 0.0lf);
        if (away) {
            w.x += 1u;  // low word even: no carry
        } else {
            if (w.x == 0u) w.y -= 1u;
            w.x -= 1u;
        }
    }
    return float(packDouble2x32(w));
}

// The CPU's safeInverse: a component below 1e-30 in magnitude becomes +-1e-30 so that slab planes
// give no NaN. The inverse is taken in float64 (a float32 division may be off by 2.5 ulp in Vulkan).
double safeInverseD(float d) {
    const float tiny = 1e-30;
    const float v = abs(d) < tiny ? (d < 0.0 || (d == 0.0 && floatBitsToUint(d) != 0u) ? -tiny : tiny) : d;
    return 1.0lf / double(v);
}
float safeInverse(float d) { return float(safeInverseD(d)); }

#endif
