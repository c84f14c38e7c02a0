#include "exact_reference.h"

#include <cmath>

#include <gmpxx.h>

namespace ivm::accuracy {
namespace {

struct Q3 {
    mpq_class x[3];
};

Q3 toQ(const ExactPoint& p) {
    Q3 q;
    for (int k = 0; k < 3; ++k) {
        q.x[k] = p.part[0][k];
        for (int s = 1; s < p.terms; ++s) q.x[k] += mpq_class(p.part[s][k]);
    }
    return q;
}
Q3 sub(const Q3& a, const Q3& b) {
    Q3 r;
    for (int k = 0; k < 3; ++k) r.x[k] = a.x[k] - b.x[k];
    return r;
}
Q3 cross(const Q3& a, const Q3& b) {
    Q3 r;
    r.x[0] = a.x[1] * b.x[2] - a.x[2] * b.x[1];
    r.x[1] = a.x[2] * b.x[0] - a.x[0] * b.x[2];
    r.x[2] = a.x[0] * b.x[1] - a.x[1] * b.x[0];
    return r;
}
mpq_class dot(const Q3& a, const Q3& b) { return a.x[0] * b.x[0] + a.x[1] * b.x[1] + a.x[2] * b.x[2]; }

}  // namespace

ExactPoint exactPoint(const double p[3]) {
    ExactPoint e;
    for (int k = 0; k < 3; ++k) e.part[0][k] = p[k];
    return e;
}
ExactPoint exactPoint(const double a[3], const double b[3]) {
    ExactPoint e = exactPoint(a);
    for (int k = 0; k < 3; ++k) e.part[1][k] = b[k];
    e.terms = 2;
    return e;
}
ExactPoint exactPoint(const double a[3], const double b[3], const double c[3]) {
    ExactPoint e = exactPoint(a, b);
    for (int k = 0; k < 3; ++k) e.part[2][k] = c[k];
    e.terms = 3;
    return e;
}

ExactHit exactIntersect(const ExactPoint& p0, const ExactPoint& p1, const ExactPoint& p2, const ExactPoint& po,
                        const ExactPoint& pd) {
    ExactHit h;
    const Q3 v0 = toQ(p0), v1 = toQ(p1), v2 = toQ(p2), o = toQ(po), d = toQ(pd);
    const Q3 e1 = sub(v1, v0), e2 = sub(v2, v0);
    // Cramer's rule on o + t d = v0 + u e1 + v e2: det = d . (e2 x e1) ... written as Moller-Trumbore's
    // identities, which are exact here.
    const Q3 P = cross(d, e2);
    const mpq_class det = dot(e1, P);
    const Q3 n = cross(e1, e2);
    const double nd = dot(n, d).get_d(), nn = dot(n, n).get_d(), dd = dot(d, d).get_d();
    h.cosine = (nn > 0 && dd > 0) ? std::fabs(nd) / std::sqrt(nn * dd) : 0.0;
    if (sgn(det) == 0) {
        h.parallel = true;
        return h;
    }
    const Q3 s = sub(o, v0);
    const mpq_class u = dot(s, P) / det;
    const Q3 Qv = cross(s, e1);
    const mpq_class v = dot(d, Qv) / det;
    const mpq_class t = dot(e2, Qv) / det;
    const mpq_class w = 1 - u - v;
    h.t = t.get_d();
    h.u = u.get_d();
    h.v = v.get_d();
    mpq_class m = w < u ? w : u;
    if (v < m) m = v;
    h.min_barycentric = m.get_d();
    h.hit = sgn(t) > 0 && sgn(m) >= 0;
    h.on_boundary = h.hit && sgn(m) == 0;
    return h;
}

}  // namespace ivm::accuracy
