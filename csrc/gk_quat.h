/* Quaternion value functions for the gimbalkit C core.
 *
 * Conventions (the same as gimbalkit.quat): Hamilton quaternions, scalar first
 * (w, x, y, z), double precision; gk_quat_multiply(p, q) composes like rotation
 * matrices, R(p * q) = R(p) R(q); an orientation is sensor-to-world (ENU).
 *
 * Every expression is written in the same order of operations as the Python
 * reference (gimbalkit/quat/ and the filter modules), so that, compiled without
 * floating-point contraction or reassociation (-ffp-contract=off, no -ffast-math),
 * the C core reproduces the reference to rounding: to the last bit where it calls the
 * same libm, within an ulp or two where it sums a short series instead (gk_sinc_cos_sq).
 */
#ifndef GK_QUAT_H
#define GK_QUAT_H

#include <math.h>

/* Function multiversioning (gcc on x86-64 Linux; elsewhere the portable build is the
 * only one): the marked function also gets clones for wider instruction sets, picked
 * once at load time. Contraction stays off in every clone (-ffp-contract=off), so all
 * clones give identical results.
 *  - GK_CLONES_SIMD, for batch loops: AVX-512 and AVX2 clones (wider SIMD).
 *  - GK_CLONES_VEX, for a filter's per-sample step, mostly scalar code: an AVX2 clone,
 *    whose three-operand VEX encoding spares register copies (measured ~13 % fewer ns
 *    per sample on the flagship filter), and an AVX-512 one, whose 32 vector registers
 *    spare spills of the flagship's many live values (~3 % more samples per second,
 *    9D and 6D; the other filters within noise); flatten inlines its helpers into each
 *    clone. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define GK_CLONES_SIMD __attribute__((target_clones("avx512f", "avx2", "default")))
#define GK_CLONES_VEX __attribute__((target_clones("avx512f", "avx2", "default"), flatten))
#else
#define GK_CLONES_SIMD
#define GK_CLONES_VEX
#endif

/* A small helper the compiler must inline, so that loops over a constant channel count
 * unroll at each call (plain `inline` elsewhere). */
#if defined(__GNUC__)
#define GK_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define GK_ALWAYS_INLINE inline
#endif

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

/* sin(a) / a and cos(a) for an angle a, rad, given a^2 (rad^2): both are even in a, so
 * callers holding a squared norm need no square root. The rotation angles of one
 * sample step (a gyro rate times dt, a filter's correction) are small, so for a^2 <=
 * 1/256 the Taylor series is summed inline: truncated after a^8 and a^10, the
 * remainders are below a^10/11! < 3e-20 and a^12/12! < 1e-23, i.e. the result is within
 * an ulp or two of libm's (the filters' C twins are held to 1e-9 of the reference, not
 * to the last bit). Larger angles take libm. */
static inline void gk_sinc_cos_sq(double a2, double *sinc, double *c)
{
    if (a2 <= 0.00390625) {
        const double z = a2;
        *sinc = 1.0 - z * (1.0 / 6.0 - z * (1.0 / 120.0 - z * (1.0 / 5040.0 - z * (1.0 / 362880.0))));
        *c = 1.0 - z * (0.5 - z * (1.0 / 24.0 - z * (1.0 / 720.0 - z * (1.0 / 40320.0 - z * (1.0 / 3628800.0)))));
    } else {
        const double a = sqrt(a2);
        *sinc = sin(a) / a;
        *c = cos(a);
    }
}

/* q / |q| for a q whose norm is 1 to within rounding (a product of unit quaternions):
 * one Newton step for 1/sqrt(n2) from 1, (3 - n2) / 2, errs by 3/8 (n2 - 1)^2, far below
 * an ulp, and spares a square root and a division on a filter's serial chain. */
static inline GkQuaternion gk_quat_renormalise(GkQuaternion q)
{
    const double n = 1.5 - 0.5 * (q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    GkQuaternion r = {q.w * n, q.x * n, q.y * n, q.z * n};
    return r;
}

/* q * exp((0, omega dt / 2)), renormalised: the exact step for a body rate omega
 * (rad/s) constant over dt (s). Same operation order as quat.integrate_s. */
static inline GkQuaternion gk_quat_integrate(GkQuaternion q, double wx, double wy, double wz, double dt)
{
    const double rx = wx * dt, ry = wy * dt, rz = wz * dt;
    const double theta = sqrt(rx * rx + ry * ry + rz * rz);
    double sinc, c;
    gk_sinc_cos_sq(0.25 * (theta * theta), &sinc, &c);
    const double k = 0.5 * sinc; /* sin(theta / 2) / theta */
    const GkQuaternion d = {c, rx * k, ry * k, rz * k};
    return gk_quat_normalise(gk_quat_multiply(q, d));
}

#endif /* GK_QUAT_H */
