/* Quaternion value functions for the gimbalkit C core.
 *
 * Conventions (the same as gimbalkit.quat): Hamilton quaternions, scalar first
 * (w, x, y, z), double precision; gk_quat_multiply(p, q) composes like rotation
 * matrices, R(p * q) = R(p) R(q); an orientation is sensor-to-world (ENU).
 *
 * Every expression is written in the same order of operations as the Python
 * reference (gimbalkit/quat.py and the filter modules), so that, compiled without
 * floating-point contraction or reassociation (-ffp-contract=off, no -ffast-math),
 * the C core reproduces the reference to the last bit where it calls the same libm.
 */
#ifndef GK_QUAT_H
#define GK_QUAT_H

#include <math.h>

typedef struct {
    double w, x, y, z;
} GkQuaternion;

typedef struct {
    double x, y, z;
} GkVector;

#define GK_QUAT_IDENTITY ((GkQuaternion){1.0, 0.0, 0.0, 0.0})

/* Hamilton product a * b. */
static inline GkQuaternion gk_quat_multiply(GkQuaternion a, GkQuaternion b)
{
    GkQuaternion r;
    r.w = a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z;
    r.x = a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y;
    r.y = a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x;
    r.z = a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w;
    return r;
}

/* q / |q| (no zero check: callers hold unit or near-unit quaternions). */
static inline GkQuaternion gk_quat_normalise(GkQuaternion q)
{
    const double n = 1.0 / sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    GkQuaternion r = {q.w * n, q.x * n, q.y * n, q.z * n};
    return r;
}

/* q v q* for a unit q, as v + w t + u x t with t = 2 u x v. */
static inline GkVector gk_quat_rotate(GkQuaternion q, GkVector v)
{
    const double tx = 2.0 * (q.y * v.z - q.z * v.y);
    const double ty = 2.0 * (q.z * v.x - q.x * v.z);
    const double tz = 2.0 * (q.x * v.y - q.y * v.x);
    GkVector r;
    r.x = v.x + q.w * tx + (q.y * tz - q.z * ty);
    r.y = v.y + q.w * ty + (q.z * tx - q.x * tz);
    r.z = v.z + q.w * tz + (q.x * ty - q.y * tx);
    return r;
}

/* q * exp((0, omega dt / 2)), renormalised: the exact step for a body rate omega
 * (rad/s) constant over dt (s). Same operation order as quat.integrate_s. */
static inline GkQuaternion gk_quat_integrate(GkQuaternion q, double wx, double wy, double wz, double dt)
{
    const double rx = wx * dt, ry = wy * dt, rz = wz * dt;
    const double theta = sqrt(rx * rx + ry * ry + rz * rz);
    const double k = theta > 0.0 ? sin(0.5 * theta) / theta : 0.5;
    const double c = cos(0.5 * theta);
    const GkQuaternion d = {c, rx * k, ry * k, rz * k};
    return gk_quat_normalise(gk_quat_multiply(q, d));
}

#endif /* GK_QUAT_H */
