// The watertight record test in GLSL: the twin of tracer/watertight_ivm.h (watertightClusterRay,
// evaluateIvm, ivmErrorBounds, intersectWatertight), the same float32 and float64 operations in the
// same order, every intermediate `precise` (no contraction, no reassociation), so the GPU accepts
// exactly the records the CPU accepts and reports the same bits (tests/gpu_test.cpp). Needs
// record_intersect.glsl (ivmDot) included first.
//
// The ray's direction is exact here (d_err = 0: the tracer's exact ray is o_world + t float32(dir)),
// so the CPU's d_err terms, each + 0 * (something finite) on a non-negative sum, are left out: they
// change no bit.
#ifndef IVM_WATERTIGHT_GLSL
#define IVM_WATERTIGHT_GLSL

// The float64 constants of watertight_ivm.h, bit for bit (little-endian words of the double).
double ivmWtConst(uint lo, uint hi) { return packDouble2x32(uvec2(lo, hi)); }
#define IVM_WT_U ivmWtConst(0x00000000u, 0x3E700000u)      /* 2^-24 */
#define IVM_WT_2U ivmWtConst(0x00000000u, 0x3E800000u)     /* 2^-23 */
#define IVM_WT_G2 ivmWtConst(0x20000040u, 0x3E800000u)     /* gamma_2 = 2u / (1 - 2u) */
#define IVM_WT_G3 ivmWtConst(0x480000D8u, 0x3E880000u)     /* gamma_3 = 3u / (1 - 3u) */
#define IVM_WT_G3_2U ivmWtConst(0x2400006Cu, 0x3E940000u)  /* gamma_3 + 2u */
#define IVM_WT_1_2U ivmWtConst(0x20000000u, 0x3FF00000u)   /* 1 + 2u */
#define IVM_WT_2U_G2 ivmWtConst(0x10000020u, 0x3E900000u)  /* 2u + gamma_2 */
#define IVM_WT_C53 ivmWtConst(0x00001000u, 0x3CA00000u)    /* 2^-53 (1 + 2^-40) */

struct IvmWtRay {
    vec3 o, d;
    dvec3 o_err;
    double vertex_err;
};

// watertightClusterRay: the error bounds of the closest-approach origin o = float32(rel + t0 d).
IvmWtRay ivmWtClusterRay(dvec3 om, vec3 d, dvec3 c, double t0, vec3 o, double vertex_err) {
    IvmWtRay r;
    r.o = o;
    r.d = d;
    r.vertex_err = vertex_err;
    for (int k = 0; k < 3; ++k) {
        precise const double rel = om[k] - c[k];
        precise const double step = t0 * double(d[k]);
        precise const double sum = ((abs(om[k]) + abs(rel)) + abs(step)) + abs(rel + step);
        precise const double e = IVM_WT_U * abs(double(o[k])) + IVM_WT_C53 * sum;
        r.o_err[k] = e;
    }
    return r;
}

// |a| . b, ((|a0| b0 + |a1| b1) + |a2| b2), as watertight_detail::absDot.
double ivmWtAbsDot(vec3 a, dvec3 b) {
    precise const double s = (abs(double(a.x)) * b.x + abs(double(a.y)) * b.y) + abs(double(a.z)) * b.z;
    return s;
}

// ivmErrorBounds: bound[k] >= |b[k] - exact b_k|; false when not bounded.
bool ivmWtBounds(vec3 r0, vec3 r1, vec3 r2, vec3 q, bool ivm12, IvmWtRay ray, float num, float qd, float t, vec3 p,
                 vec3 b, out dvec3 bound) {
    bound = dvec3(0.0lf);
    vec3 rows[3] = vec3[3](r0, r1, r2);
    dvec3 aq, qerr, ao, ad;
    for (int k = 0; k < 3; ++k) {
        aq[k] = abs(double(q[k]));
        precise const double rsum = (abs(double(r0[k])) + abs(double(r1[k]))) + abs(double(r2[k]));
        precise const double qe = ivm12 ? IVM_WT_2U * aq[k] : IVM_WT_2U_G2 * rsum;
        qerr[k] = qe;
        ao[k] = abs(double(ray.o[k]));
        ad[k] = abs(double(ray.d[k]));
    }
    precise double qo_abs = 0.0lf, qd_abs = 0.0lf, q_oerr = 0.0lf, qerr_o = 0.0lf, qerr_d = 0.0lf, q1 = 0.0lf;
    for (int k = 0; k < 3; ++k) {
        qo_abs = qo_abs + aq[k] * ao[k];
        qd_abs = qd_abs + aq[k] * ad[k];
        q_oerr = q_oerr + (aq[k] + qerr[k]) * ray.o_err[k];
        qerr_o = qerr_o + qerr[k] * ao[k];
        qerr_d = qerr_d + qerr[k] * ad[k];
        q1 = q1 + (aq[k] + qerr[k]);
    }
    const double N = abs(double(num)), D = abs(double(qd)), T = abs(double(t));
    precise const double eN = ((IVM_WT_U * N + IVM_WT_G3 * qo_abs) + qerr_o) + q_oerr;
    precise const double eD = IVM_WT_G3 * qd_abs + qerr_d;
    if (!(D > eD)) return false;
    precise const double dt = (IVM_WT_U * T + eN / D) + ((N + eN) * eD) / (D * (D - eD));
    precise const double sum_b = (abs(double(b.x)) + abs(double(b.y))) + abs(double(b.z));
    if (isnan(sum_b)) return false;
    dvec3 ap, pe;
    for (int k = 0; k < 3; ++k) {
        ap[k] = abs(double(p[k]));
        precise const double e = IVM_WT_G2 * (ao[k] + T * ad[k]) + ray.o_err[k];
        pe[k] = e;
    }
    dvec3 delta, rd, rn;
    for (int k = 0; k < 3; ++k) {
        const vec3 r = rows[k];
        precise const double dk = abs(double(ivmDot(r, ray.d))) + IVM_WT_G3_2U * ivmWtAbsDot(r, ad);
        rd[k] = dk;
        precise const double nk = (abs(double(r.x)) + abs(double(r.y))) + abs(double(r.z));
        rn[k] = nk;
        precise const double de = (IVM_WT_G3_2U * ivmWtAbsDot(r, ap) + IVM_WT_1_2U * ivmWtAbsDot(r, pe)) + dt * rd[k];
        delta[k] = de;
    }
    dvec3 A;
    precise double sum_a = 0.0lf;
    for (int k = 0; k < 3; ++k) {
        precise const double a = rn[k] * ray.vertex_err + ((q1 * ray.vertex_err) * rd[k]) / (D - eD);
        A[k] = a;
        sum_a = sum_a + a;
    }
    if (!(sum_a < 0.5lf)) return false;
    precise const double S = (((sum_b + delta.x) + delta.y) + delta.z) / (1.0lf - sum_a);
    for (int k = 0; k < 3; ++k) {
        precise const double bk = 2.0lf * (delta[k] + A[k] * S);
        bound[k] = bk;
    }
    return true;
}

// intersectWatertight: hit iff tnear < t < tfar and every b_k >= 0 or, failing that, >= -bound_k;
// b1, b2 of a hit clamped at 0 (b < 0 ? 0 : b, as the CPU).
bool ivmIntersectWatertight(vec3 r0, vec3 r1, vec3 r2, vec3 q, bool ivm12, IvmWtRay ray, float tnear, float tfar,
                            out float t, out float b1, out float b2) {
    t = 0.0;
    b1 = 0.0;
    b2 = 0.0;
    precise const float qd = ivmDot(q, ray.d);
    if (qd == 0.0) return false;
    precise const float num = 1.0 - ivmDot(q, ray.o);
    precise const float tt = float(double(num) / double(qd));
    if (!(tt > tnear && tt < tfar)) return false;
    precise const vec3 p = ray.o + tt * ray.d;
    const vec3 b = vec3(ivmDot(r0, p), ivmDot(r1, p), ivmDot(r2, p));
    if (!(b.x >= 0.0 && b.y >= 0.0 && b.z >= 0.0)) {
        dvec3 bound;
        if (!ivmWtBounds(r0, r1, r2, q, ivm12, ray, num, qd, tt, p, b, bound)) return false;
        for (int k = 0; k < 3; ++k)
            if (!(double(b[k]) >= -bound[k])) return false;
    }
    t = tt;
    b1 = b.y < 0.0 ? 0.0 : b.y;
    b2 = b.z < 0.0 ? 0.0 : b.z;
    return true;
}

#endif
