/* Batch quaternion kernels; see gk_quat_array.h. Each loop body is the float
 * expression of the matching numpy kernel in gimbalkit/quat/_array.py and
 * gimbalkit/quat/_euler.py, in the same order of operations. */
#include "gk_quat_array.h"

#include <float.h>
#include <math.h>

#include "gk_quat.h" /* GK_CLONES_SIMD (AVX-512 and AVX2 clones of the batch loops), GK_ALWAYS_INLINE */
#include "gk_slerp_avx512.h"
#include "gk_vecmath.h"

#define GK_PI 3.141592653589793

/* A sum of finite values is finite (short of overflow, which only costs a detour
 * through the caller's own check); any NaN or infinity makes it non-finite. */
static inline unsigned not_finite(double sum)
{
    return !(fabs(sum) <= DBL_MAX);
}

GK_CLONES_SIMD
GkStatus gk_multiply_array(const double *p, size_t p_step, const double *q, size_t q_step,
                           double *out, size_t n)
{
    unsigned bad = 0;
    for (size_t i = 0; i < n; i++, p += p_step, q += q_step, out += 4) {
        const double pw = p[0], px = p[1], py = p[2], pz = p[3];
        const double qw = q[0], qx = q[1], qy = q[2], qz = q[3];
        bad |= not_finite(pw + px + py + pz + qw + qx + qy + qz);
        out[0] = pw * qw - px * qx - py * qy - pz * qz;
        out[1] = pw * qx + px * qw + py * qz - pz * qy;
        out[2] = pw * qy - px * qz + py * qw + pz * qx;
        out[3] = pw * qz + px * qy - py * qx + pz * qw;
    }
    return bad ? GK_NOT_FINITE : GK_OK;
}

GK_CLONES_SIMD
GkStatus gk_rotate_array(const double *q, size_t q_step, const double *v, size_t v_step,
                         double *out, size_t n)
{
    unsigned bad = 0, zero = 0;
    for (size_t i = 0; i < n; i++, q += q_step, v += v_step, out += 3) {
        const double w = q[0], x = q[1], y = q[2], z = q[3];
        const double vx = v[0], vy = v[1], vz = v[2];
        bad |= not_finite(w + x + y + z + vx + vy + vz);
        const double n2 = w * w + x * x + y * y + z * z;
        zero |= n2 < DBL_MIN;
        /* 2/|q|^2 reads any non-zero q as the rotation it represents. */
        const double s = 2.0 / n2;
        const double tx = s * (y * vz - z * vy);
        const double ty = s * (z * vx - x * vz);
        const double tz = s * (x * vy - y * vx);
        out[0] = vx + w * tx + (y * tz - z * ty);
        out[1] = vy + w * ty + (z * tx - x * tz);
        out[2] = vz + w * tz + (x * ty - y * tx);
    }
    return bad ? GK_NOT_FINITE : zero ? GK_ZERO_NORM : GK_OK;
}

/* ---------------------------------------------------------------------------- slerp
 *
 * Two passes per block of SLERP_BLOCK rows (a block's inputs and output stay in L1/L2
 * between them):
 *
 * 1. slerp_fast: every row by the cheap formulation below, flagging in irr[] the rows it
 *    does not serve: t exactly 0 or 1 (the reference's endpoints are bit-exact), theta
 *    below the nlerp threshold, norms outside [1e-50, 1e50] (where the products below
 *    could leave the double range).
 * 2. slerp_exact, only in blocks with a flagged row: the flagged rows again by the
 *    reference's own sequence (normalise, chord, divide by sin theta, nlerp), one by one
 *    when few, as vectors over the block when many (then ~1.6x the old single-pass
 *    kernel's cost for such blocks: t = 0 or 1 everywhere, coincident inputs).
 *
 * A row's result depends only on the row (never on the block, its neighbours, or which
 * specialisation ran it), so any slicing of a batch gives identical bits.
 *
 * The fast formulation (per row, a = q0, b = q1, s0 = |a|, s1 = |b|, g = +-1 the
 * shortest-arc sign of a.b):
 *  - No normalisation: scaling both inputs by s0 s1, d = g s0 b - s1 a and
 *    s = g s0 b + s1 a are s0 s1 (B - A) and s0 s1 (B + A) for the unit A, B, so
 *    tan(theta/2) = |d| / |s| without any division, with the same rounding per
 *    component as the reference's b k1 - a k0; |s|^2 = 2 (n0 n1 + s0 s1 |a.b|) from
 *    the norms (positive terms), only |d|^2 needs its components;
 *  - theta/2 = atan2(sqrt(dd ss), ss) (dd = |d|^2, ss = |s|^2): the same angle as
 *    atan2(sqrt(dd), sqrt(ss)) with one square root instead of two; the arguments are
 *    >= 0 with ratio <= 1 (+ rounding), so gk_atan2's folding and signs drop out, and 3
 *    reduction nodes tan(k pi/8) with gk_atan_pio16 replace its 5;
 *  - sin theta = 2 tan(theta/2) / (1 + tan^2(theta/2)) = 2 sqrt(dd ss) / (dd + ss) (the
 *    double-angle identity), no third sine polynomial;
 *  - one division per row: R = 1 / (D 2 sqrt(dd ss) s0 s1), with D the atan reduction's
 *    denominator; its numerator, 1/(s0 sin theta) and 1/(s1 sin theta) are products
 *    with R;
 *  - unit inputs (|n - 1| < 2^-27, the usual case: rows normalised in double are within
 *    a few 2^-53): s = sqrt(n) by 1 + e/2, e = n - 1 (truncation e^2/8 < 2^-57). A row
 *    uses the series exactly when it is unit; the specialisation that omits the square
 *    roots runs only on blocks whose rows are all unit (guessed from the previous block,
 *    redone when the guess was wrong);
 *  - t in [0, 1]: t theta and (1 - t) theta lie in [0, pi/2], the sine (the fitted
 *    gk_sin_pio2_short) needs no range reduction; rows with other t reduce by k pi, the
 *    specialisation without reduction runs on blocks whose t are all in [0, 1].
 *
 * Cost (Zen 4, AVX-512 clone, unit rows, data in cache): ~6 ns = ~22 cycles per row
 * (the previous single-pass loop: ~12.6 ns), ~30 instructions per row. It is compute
 * bound, not memory bound: 83 vector multiplies and 24 shuffles per 8 rows keep the two
 * multiply pipes busy ~13 cycles per row, dependency latency the rest. On CPUs with
 * AVX-512F, gk_slerp_avx512.c's intrinsics pass replaces pass 1 (~16 cycles per row);
 * pass 2 is shared.
 */
#define SLERP_BLOCK GK_SLERP_BLOCK
#define SLERP_UNIT_TOL 7.450580596923828e-09 /* 2^-27 */
#define SLERP_NORM_MIN 1e-50
#define SLERP_NORM_MAX 1e50


typedef GkSlerpFlags SlerpFlags;

/* sin(x) for a row: reduced by k pi only when `reduce` (else |x| <= pi/2 + rounding,
 * k = 0 and the result is bit-identical to the reduced one's). */
static GK_ALWAYS_INLINE double slerp_sin(double x, unsigned reduce)
{
    const double shifter = 6755399441055744.0;
    const double k = reduce ? (x * (0.5 * GK_2_OVER_PI) + shifter) - shifter : 0.0;
    const double r = (x - k * (2.0 * GK_PIO2_HI)) - k * (2.0 * GK_PIO2_LO);
    const double v = gk_sin_pio2_short(r);
    return ((int)k & 1) ? -v : v;
}

/* Pass 1 over rows [0, n): q0, q1 rows `s0`, `s1` doubles apart (4 or 0), t `st` apart
 * (1 or 0); constants at the call make the row loads contiguous or broadcast. */
static GK_ALWAYS_INLINE SlerpFlags slerp_fast(const double *restrict q0, size_t s0, const double *restrict q1,
                                size_t s1, const double *restrict t, size_t st, double threshold,
                                double *restrict out, double *restrict irr, size_t n,
                                int all_unit, int reduce)
{
    /* 32-bit flags: gcc then vectorises by 16 rows, two vectors of doubles side by side,
     * whose independent chains (square root, division, polynomials: ~250 cycles of
     * latency per vector) overlap; with 64-bit flags it runs one vector at a time and is
     * ~25 % slower. */
    unsigned bad = 0, zero = 0, irregular = 0, nonunit = 0;
    for (size_t i = 0; i < n; i++) {
        const double aw = q0[i * s0], ax = q0[i * s0 + 1], ay = q0[i * s0 + 2], az = q0[i * s0 + 3];
        const double bw = q1[i * s1], bx = q1[i * s1 + 1], by = q1[i * s1 + 2], bz = q1[i * s1 + 3];
        const double ti = t[i * st];
        const double n0 = aw * aw + ax * ax + ay * ay + az * az;
        const double n1 = bw * bw + bx * bx + by * by + bz * bz;
        /* NaN or infinity in a component makes its norm non-finite (so does a finite
         * component above 1e154: the reference then decides). All-unit blocks skip the
         * norm checks: a row failing one is not unit, and the block is redone. */
        bad |= !(fabs(ti) <= GK_TRIG_MAX);
        if (!all_unit) {
            bad |= !(n0 + n1 <= DBL_MAX);
            zero |= (n0 < DBL_MIN) | (n1 < DBL_MIN);
        }
        const double e0 = n0 - 1.0, e1 = n1 - 1.0;
        const unsigned u0 = fabs(e0) < SLERP_UNIT_TOL, u1 = fabs(e1) < SLERP_UNIT_TOL;
        nonunit |= !(u0 & u1);
        const double ser0 = 1.0 + 0.5 * e0, ser1 = 1.0 + 0.5 * e1;
        const double r0 = all_unit ? ser0 : u0 ? ser0 : sqrt(n0);
        const double r1 = all_unit ? ser1 : u1 ? ser1 : sqrt(n1);
        const double r01 = r0 * r1;
        const double dot = aw * bw + ax * bx + ay * by + az * bz;
        const double g0 = dot < 0.0 ? -r0 : r0;
        const double dw = g0 * bw - r1 * aw, dx = g0 * bx - r1 * ax;
        const double dy = g0 * by - r1 * ay, dz = g0 * bz - r1 * az;
        const double dd = dw * dw + dx * dx + dy * dy + dz * dz;
        /* |g0 b + r1 a|^2 = 2 (n0 n1 + s0 s1 |a.b|): a sum of positive terms, no
         * cancellation (unlike |d|^2, which needs its components). */
        const double ss = 2.0 * (n0 * n1 + r01 * fabs(dot));
        const double m = sqrt(dd * ss);
        /* atan(m / ss) = atan(c_k) + atan((m - c_k ss) / (ss + c_k m)) with the nearest
         * c_k = tan(k pi/8), k = 0, 1, 2 (m / ss <= 1 on the shortest arc): |u| <=
         * tan(pi/16), where gk_atan_pio16 serves. Comparisons as m > b ss, no division;
         * rounding near a boundary only picks the neighbour node, equally accurate. */
        const double num = m, den = ss;
        double c = 0.0, ac = 0.0;
        /* boundaries tan(pi/16), tan(3 pi/16); nodes tan(pi/8), 1; atan: pi/8, pi/4 */
        c = num > 0.198912367379658 * den ? 0.41421356237309503 : c;
        ac = num > 0.198912367379658 * den ? 0.39269908169872414 : ac;
        c = num > 0.6681786379192989 * den ? 1.0 : c;
        ac = num > 0.6681786379192989 * den ? 0.7853981633974483 : ac;
        const double D = den + c * num;
        const double Q = (m + m) * r01;
        const double R = 1.0 / (D * Q);
        const double u = ((num - c * den) * Q) * R;
        const double theta = 2.0 * (ac + gk_atan_pio16(u));
        const double hs = ((dd + ss) * D) * R; /* 1 / (s0 s1 sin theta) */
        const unsigned extreme = all_unit ? 0
                                 : !(n0 >= SLERP_NORM_MIN && n0 <= SLERP_NORM_MAX)
                                   | !(n1 >= SLERP_NORM_MIN && n1 <= SLERP_NORM_MAX);
        const unsigned flag = (ti == 0.0) | (ti == 1.0) | !(theta >= threshold) | extreme;
        irregular |= flag;
        irr[i] = flag ? 1.0 : 0.0;
        const unsigned red = reduce && !(ti >= 0.0 && ti <= 1.0);
        const double w0 = slerp_sin((1.0 - ti) * theta, red) * (hs * r1);
        const double w1 = slerp_sin(ti * theta, red) * (hs * g0);
        out[4 * i] = w0 * aw + w1 * bw;
        out[4 * i + 1] = w0 * ax + w1 * bx;
        out[4 * i + 2] = w0 * ay + w1 * by;
        out[4 * i + 3] = w0 * az + w1 * bz;
    }
    SlerpFlags f = {bad, zero, irregular, nonunit};
    return f;
}

/* Pass 2: the flagged rows by the reference's sequence (gimbalkit/quat/_array.py, slerp):
 * normalise, chord angle, sin(t theta) / sin(theta) divided out (sin theta / sin theta is
 * exactly 1: exact endpoints), normalised lerp below the threshold. `dense` (many flagged
 * rows, e.g. t = 0 for all, or q0 = q1): every row, into `out` = scratch rows as vectors,
 * the caller keeps the flagged ones; else row by row straight into the output for the
 * flagged ones only. Same bits either way. */
static GK_ALWAYS_INLINE void slerp_exact(const double *restrict q0, size_t s0, const double *restrict q1,
                           size_t s1, const double *restrict t, size_t st, double threshold,
                           double *restrict out, const double *restrict irr, size_t n, int dense)
{
    for (size_t i = 0; i < n; i++) {
        if (!dense && irr[i] == 0.0)
            continue;
        double aw = q0[i * s0], ax = q0[i * s0 + 1], ay = q0[i * s0 + 2], az = q0[i * s0 + 3];
        double bw = q1[i * s1], bx = q1[i * s1 + 1], by = q1[i * s1 + 2], bz = q1[i * s1 + 3];
        const double ti = t[i * st];
        const double n0 = aw * aw + ax * ax + ay * ay + az * az;
        const double n1 = bw * bw + bx * bx + by * by + bz * bz;
        const double k0 = 1.0 / sqrt(n0);
        aw *= k0, ax *= k0, ay *= k0, az *= k0;
        /* Shortest arc: q1 and -q1 are the same rotation; take the one on q0's side. */
        const double k1p = 1.0 / sqrt(n1);
        const double k1 = aw * bw + ax * bx + ay * by + az * bz < 0.0 ? -k1p : k1p;
        bw *= k1, bx *= k1, by *= k1, bz *= k1;
        /* |q1 - q0| = 2 sin(theta/2), |q1 + q0| = 2 cos(theta/2): atan2 never leaves
         * its domain and stays accurate near 0. */
        const double dw = bw - aw, dx = bx - ax, dy = by - ay, dz = bz - az;
        const double sw = bw + aw, sx = bx + ax, sy = by + ay, sz = bz + az;
        const double theta = 2.0 * gk_atan2(sqrt(dw * dw + dx * dx + dy * dy + dz * dz),
                                            sqrt(sw * sw + sx * sx + sy * sy + sz * sz));
        const int small = theta < threshold;
        const double sn = gk_sin(theta);
        const double w0 = small ? 1.0 - ti : gk_sin((1.0 - ti) * theta) / sn;
        const double w1 = small ? ti : gk_sin(ti * theta) / sn;
        const double rw = w0 * aw + w1 * bw, rx = w0 * ax + w1 * bx;
        const double ry = w0 * ay + w1 * by, rz = w0 * az + w1 * bz;
        const double kn = small ? 1.0 / sqrt(rw * rw + rx * rx + ry * ry + rz * rz) : 1.0;
        out[4 * i] = rw * kn, out[4 * i + 1] = rx * kn, out[4 * i + 2] = ry * kn;
        out[4 * i + 3] = rz * kn;
    }
}

GK_CLONES_SIMD
GkStatus gk_slerp_array(const double *q0, size_t q0_step, const double *q1, size_t q1_step,
                        const double *t, size_t t_step, double nlerp_threshold,
                        double *out, size_t n)
{
    const double thr = nlerp_threshold;
    const int contiguous = q0_step == 4 && q1_step == 4 && (t_step == 1 || t_step == 0);
#if GK_HAVE_SLERP_AVX512
    const int avx512 = (q0_step == 4 || q0_step == 0) && (q1_step == 4 || q1_step == 0)
                       && (t_step == 1 || t_step == 0) && gk_slerp_avx512_active();
#else
    const int avx512 = 0;
#endif
    unsigned zero = 0;
    int guess_unit = 1;
    double irr[SLERP_BLOCK], ex[5 * SLERP_BLOCK];
    for (size_t start = 0; start < n; start += SLERP_BLOCK) {
        const size_t m = n - start < SLERP_BLOCK ? n - start : SLERP_BLOCK;
        const double *a = q0 + start * q0_step, *b = q1 + start * q1_step, *tt = t + start * t_step;
        double *o = out + 4 * start;
        SlerpFlags f;
        if (avx512) {
            f = gk_slerp_fast_avx512(a, q0_step, b, q1_step, tt, t_step, thr, o, irr, m);
        } else if (contiguous) {
            unsigned outside = 0;
            for (size_t i = 0; i < (t_step ? m : 1); i++)
                outside |= !(tt[i] >= 0.0 && tt[i] <= 1.0);
#define SLERP_RUN(UNIT)                                                                        \
    (t_step ? (outside ? slerp_fast(a, 4, b, 4, tt, 1, thr, o, irr, m, UNIT, 1)                 \
                       : slerp_fast(a, 4, b, 4, tt, 1, thr, o, irr, m, UNIT, 0))                \
            : (outside ? slerp_fast(a, 4, b, 4, tt, 0, thr, o, irr, m, UNIT, 1)                 \
                       : slerp_fast(a, 4, b, 4, tt, 0, thr, o, irr, m, UNIT, 0)))
            if (guess_unit) {
                f = SLERP_RUN(1);
                if (f.nonunit) {
                    guess_unit = 0;
                    f = SLERP_RUN(0);
                }
            } else {
                f = SLERP_RUN(0);
                guess_unit = !f.nonunit;
            }
#undef SLERP_RUN
        } else {
            f = slerp_fast(a, q0_step, b, q1_step, tt, t_step, thr, o, irr, m, 0, 1);
        }
        if (f.bad)
            return GK_NOT_FINITE;
        zero |= f.zero;
        if (f.irregular && !f.zero) {
            size_t flagged = 0;
            for (size_t i = 0; i < m; i++)
                flagged += irr[i] != 0.0;
            if (8 * flagged < m) {
                slerp_exact(a, q0_step, b, q1_step, tt, t_step, thr, o, irr, m, 0);
            } else {
                /* Dense: all rows as vectors into scratch rows, then keep the flagged ones.
                 * Contiguous inputs with t as a row of its own (constant steps: vector
                 * loads; a broadcast t as a loop invariant defeats gcc's vectoriser). */
                double *rows = ex + SLERP_BLOCK;
                if (contiguous) {
                    for (size_t i = 0; i < m; i++)
                        ex[i] = tt[i * t_step];
                    slerp_exact(a, 4, b, 4, ex, 1, thr, rows, irr, m, 1);
                } else {
                    slerp_exact(a, q0_step, b, q1_step, tt, t_step, thr, rows, irr, m, 1);
                }
                for (size_t j = 0; j < 4 * m; j++)
                    o[j] = irr[j / 4] != 0.0 ? rows[j] : o[j];
            }
        }
    }
    return zero ? GK_ZERO_NORM : GK_OK;
}

GK_CLONES_SIMD
GkStatus gk_to_matrix_array(const double *q, double *out, size_t n)
{
    unsigned bad = 0, zero = 0;
    for (size_t i = 0; i < n; i++, q += 4, out += 9) {
        const double w = q[0], x = q[1], y = q[2], z = q[3];
        bad |= not_finite(w + x + y + z);
        const double n2 = w * w + x * x + y * y + z * z;
        zero |= n2 < DBL_MIN;
        const double s = 2.0 / n2;
        const double xs = x * s, ys = y * s, zs = z * s;
        const double wx = w * xs, wy = w * ys, wz = w * zs;
        const double xx = x * xs, xy = x * ys, xz = x * zs;
        const double yy = y * ys, yz = y * zs, zz = z * zs;
        out[0] = 1.0 - (yy + zz);
        out[1] = xy - wz;
        out[2] = xz + wy;
        out[3] = xy + wz;
        out[4] = 1.0 - (xx + zz);
        out[5] = yz - wx;
        out[6] = xz - wy;
        out[7] = yz + wx;
        out[8] = 1.0 - (xx + yy);
    }
    return bad ? GK_NOT_FINITE : zero ? GK_ZERO_NORM : GK_OK;
}

GK_CLONES_SIMD
GkStatus gk_from_matrix_array(const double *m, double *out, size_t n)
{
    unsigned bad = 0;
    for (size_t i = 0; i < n; i++, m += 9, out += 4) {
        const double m00 = m[0], m01 = m[1], m02 = m[2];
        const double m10 = m[3], m11 = m[4], m12 = m[5];
        const double m20 = m[6], m21 = m[7], m22 = m[8];
        bad |= not_finite(m00 + m01 + m02 + m10 + m11 + m12 + m20 + m21 + m22);
        const double tr = m00 + m11 + m22;
        double w, x, y, z;
        /* Pivot on the largest of trace and diagonal (first on ties, as np.argmax);
         * each formula gives 4 c q for the pivot component c, normalised below. The four
         * pivots sum to 4, so the chosen one is >= 1 and the norm is never small. */
        if (tr >= m00 && tr >= m11 && tr >= m22) {
            w = 1.0 + tr, x = m21 - m12, y = m02 - m20, z = m10 - m01;
        } else if (m00 >= m11 && m00 >= m22) {
            w = m21 - m12, x = 1.0 + 2.0 * m00 - tr, y = m01 + m10, z = m02 + m20;
        } else if (m11 >= m22) {
            w = m02 - m20, x = m01 + m10, y = 1.0 + 2.0 * m11 - tr, z = m12 + m21;
        } else {
            w = m10 - m01, x = m02 + m20, y = m12 + m21, z = 1.0 + 2.0 * m22 - tr;
        }
        const double scale = (w < 0.0 ? -1.0 : 1.0) / sqrt(w * w + x * x + y * y + z * z);
        out[0] = w * scale, out[1] = x * scale, out[2] = y * scale, out[3] = z * scale;
    }
    return bad ? GK_NOT_FINITE : GK_OK;
}

/* q * (c + s e_k) on four components, as euler._right_mul_axis. */
static inline void right_mul_axis(double q[4], int k, double c, double s)
{
    const int a1 = (k + 1) % 3, a2 = (k + 2) % 3;
    const double w = q[0], v[3] = {q[1], q[2], q[3]};
    double nv[3] = {v[0] * c, v[1] * c, v[2] * c};
    nv[k] = nv[k] + w * s;
    nv[a1] = nv[a1] + v[a2] * s;
    nv[a2] = nv[a2] - v[a1] * s;
    q[0] = w * c - v[k] * s;
    q[1] = nv[0], q[2] = nv[1], q[3] = nv[2];
}

GK_CLONES_SIMD
GkStatus gk_from_euler_array(GkEulerSequence seq, const double *angles, double scale,
                             double *out, size_t n)
{
    const int i0 = seq.axes[0], j = seq.axes[1], k = seq.axes[2];
    /* Angles are given in the sequence's order; extrinsic products run in reverse. */
    const int o0 = seq.intrinsic ? 0 : 2, o2 = seq.intrinsic ? 2 : 0;
    unsigned bad = 0;
    for (size_t r = 0; r < n; r++, angles += 3, out += 4) {
        const double h0 = angles[o0] * scale, h1 = angles[1] * scale, h2 = angles[o2] * scale;
        bad |= not_finite(h0 + h1 + h2);
        bad |= !(fabs(h0) <= GK_TRIG_MAX && fabs(h1) <= GK_TRIG_MAX && fabs(h2) <= GK_TRIG_MAX);
        double s0, c0, s1, c1, s2, c2;
        gk_sincos(h0, &s0, &c0);
        gk_sincos(h1, &s1, &c1);
        gk_sincos(h2, &s2, &c2);
        const double zero = c0 * 0.0;
        double q[4] = {c0, zero, zero, zero};
        q[1 + i0] = s0;
        right_mul_axis(q, j, c1, s1);
        right_mul_axis(q, k, c2, s2);
        out[0] = q[0], out[1] = q[1], out[2] = q[2], out[3] = q[3];
    }
    return bad ? GK_NOT_FINITE : GK_OK;
}

static inline double wrap_pi(double x)
{
    /* Inputs lie in (-2 pi, 2 pi]; fold into [-pi, pi] without a remainder's rounding. */
    if (x > GK_PI)
        x = x - 2.0 * GK_PI;
    if (x < -GK_PI)
        x = x + 2.0 * GK_PI;
    return x;
}

GK_CLONES_SIMD
GkStatus gk_to_euler_array(GkEulerSequence seq, const double *q, double tolerance, double unit,
                           double *out, size_t n, size_t *n_locked)
{
    const int i = seq.axes[0], j = seq.axes[1];
    const int proper = seq.axes[0] == seq.axes[2];
    const int m = 3 - i - j;                              /* the axis that is neither i nor j */
    const double eps = (j - i + 3) % 3 == 1 ? 1.0 : -1.0; /* sign of the permutation (i, j, m) */
    unsigned bad = 0, zero = 0;
    size_t locked_rows = 0;
    for (size_t r = 0; r < n; r++, q += 4, out += 3) {
        double w = q[0], qi = q[1 + i], qj = q[1 + j], qm = q[1 + m];
        bad |= not_finite(w + qi + qj + qm);
        const double n2 = w * w + qi * qi + qj * qj + qm * qm;
        zero |= n2 < DBL_MIN;
        /* hypot() below is sqrt(a^2 + b^2): rows whose squares could under- or overflow
         * are left to the reference. */
        bad |= !(n2 >= 1e-280 && n2 <= 1e280);
        if (!proper) {
            /* q * e_j(pi/2) = e_i(alpha) e_j(beta + pi/2) e_i(-eps gamma) (Bernardes &
             * Viollet 2022); the 1/sqrt(2) scale drops out of every atan2. */
            const double w2 = w - qj, qi2 = qi - eps * qm, qj2 = qj + w, qm2 = qm + eps * qi;
            w = w2, qi = qi2, qj = qj2, qm = qm2;
        }
        double beta = 2.0 * gk_atan2(sqrt(qj * qj + qm * qm), sqrt(w * w + qi * qi));
        const double sigma = gk_atan2(qi, w);
        const double delta = gk_atan2(eps * qm, qj);
        double alpha = sigma + delta;
        double gamma = sigma - delta;
        const int lock0 = beta <= tolerance;
        const int lock_pi = beta >= GK_PI - tolerance;
        /* At lock only alpha + gamma (beta ~ 0) or alpha - gamma (beta ~ pi) is defined:
         * the user's third angle is zeroed (gamma intrinsic, alpha extrinsic). Selects,
         * not branches, so the loop vectorises. */
        const int locked = lock0 | lock_pi;
        const double alpha_l = seq.intrinsic ? (lock0 ? 2.0 * sigma : 2.0 * delta) : 0.0;
        const double gamma_l = seq.intrinsic ? 0.0 : (lock0 ? 2.0 * sigma : -2.0 * delta);
        alpha = locked ? alpha_l : alpha;
        gamma = locked ? gamma_l : gamma;
        locked_rows += (size_t)locked;
        if (!proper) {
            beta = beta - 0.5 * GK_PI;
            gamma = -eps * gamma;
        }
        alpha = wrap_pi(alpha);
        gamma = wrap_pi(gamma);
        const double first = seq.intrinsic ? alpha : gamma;
        const double third = seq.intrinsic ? gamma : alpha;
        out[0] = first * unit;
        out[1] = beta * unit;
        out[2] = third * unit;
    }
    *n_locked = locked_rows;
    return bad ? GK_NOT_FINITE : zero ? GK_ZERO_NORM : GK_OK;
}
