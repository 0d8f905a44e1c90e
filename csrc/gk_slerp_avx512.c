/* AVX-512 build of the batch slerp's first pass; see gk_slerp_avx512.h, and the
 * formulation notes above slerp_fast in gk_quat_array.c, which this follows except where
 * said below.
 *
 * Why intrinsics: gcc vectorises the portable loop 16 rows at a time, and each vector's
 * chain (square root, division, three polynomials: ~250 cycles of latency) leaves the
 * multiply pipes idle about half the time. Here two independent groups of 8 rows go
 * through each step side by side, with fused multiply-adds, the row transposes are
 * explicit shuffles, and all row loads of an iteration come first, so that their cache
 * misses overlap (loading each group just before its arithmetic cost ~1 ns per row at
 * N = 1e6). Zen 4, unit rows: ~16 cycles per row in cache instead of ~22, and 5.0 ms
 * instead of 7.1 ms for N = 1e6 (floor, np.add over the same bytes: 2.5 to 3.6 ms).
 *
 * Per group of 8 rows, a = q0, b = q1 (raw, not normalised), lanes hold the rows in the
 * order 0 2 1 3 4 6 5 7 (what two levels of unpack and 128-bit shuffles give):
 *  - s = b + a, d = b - a, p = |s|^2, q = |d|^2, r = s.d = |b|^2 - |a|^2: three dot
 *    products give what the portable pass takes four for. a.b < 0 exactly when p < q
 *    (p - q = 4 a.b; rows within rounding of a.b = 0, i.e. within ~1e-15 rad of a
 *    quarter turn, may take the other, equally short, arc), and the shortest-arc chord
 *    and sum are min(p, q) and max(p, q): no sign flip of b before the products;
 *  - unit rows, |n - 1| < 2^-27 for both norms: with e = n - 1, sigma = (e0 + e1) / 2 =
 *    (p + q) / 4 - 1 and h = (e1 - e0) / 2 = r / 2, the unit chord and sum scaled by
 *    s0 s1 (the portable pass's dd, ss over s0 s1) are X = min(p, q) - h^2 and
 *    Y = max(p, q) - h^2, because |g b - a|^2 = (s0 - s1)^2 + 2 s0 s1 (1 - cos) and
 *    s0 - s1 = h (1 + O(e)); the error of that, below 2^-81 absolutely, is far under the
 *    rounding of X for any row above the nlerp threshold; 1/s0 = 1 - e0/2 to 3 e0^2/8 <
 *    2^-55;
 *  - other rows (rare: a branch per 4 groups) take the portable pass's square roots and
 *    scaled chord g s0 b - s1 a, lane by lane, and its bad, zero and extreme-norm flags;
 *  - tan(theta/2) = sqrt(X Y) / Y, reduced on tan(k pi/8), gk_atan_pio16; one division
 *    for 1 / (D m) and 1 / sin theta = (X + Y) / (2 m); the two sines by
 *    gk_sin_pio2_short on 2 t phi and (2 - 2 t) phi, phi = theta / 2, reduced by k pi
 *    (as gk_sin) only in groups whose t leave [0, 1] (k = 0 leaves the argument
 *    unchanged, so a row's bits do not depend on its group);
 *  - out = w0 a + w1 b from the rows reloaded (they stay in L1), the weights spread to
 *    each row's 4 lanes, the shortest-arc sign in w1.
 */
#include "gk_slerp_avx512.h"

#if GK_HAVE_SLERP_AVX512

#include <float.h>
#include <immintrin.h>
#include <string.h>

#include "gk_vecmath.h"

#define T512 __attribute__((target("avx512f")))
#define GROUPS 2 /* groups of 8 rows side by side: independent chains for the FMA pipes (4 measured no faster: spills) */
#define SLERP_UNIT_TOL 7.450580596923828e-09 /* 2^-27 */

typedef __m512d V;

#define SET1 _mm512_set1_pd
#define FMA _mm512_fmadd_pd   /* a b + c */
#define FNMA _mm512_fnmadd_pd /* c - a b */
#define FMS _mm512_fmsub_pd   /* a b - c */
#define MUL _mm512_mul_pd
#define ADD _mm512_add_pd
#define SUB _mm512_sub_pd
#define CMP _mm512_cmp_pd_mask
#define AS_I _mm512_castpd_si512
#define AS_D _mm512_castsi512_pd
/* Bitwise AND / XOR of doubles through the integer forms (the pd forms need AVX512DQ). */
#define AND(a, b) AS_D(_mm512_and_si512(AS_I(a), AS_I(b)))
#define XOR(a, b) AS_D(_mm512_xor_si512(AS_I(a), AS_I(b)))

static int avx512_selected = 1;

int gk_slerp_avx512_active(void)
{
    static int has = -1;
    if (has < 0) {
        __builtin_cpu_init();
        has = __builtin_cpu_supports("avx512f") != 0;
    }
    return has && avx512_selected;
}

int gk_slerp_avx512_select(int on)
{
    avx512_selected = on != 0;
    return gk_slerp_avx512_active();
}

/* 8 rows of 4 doubles (s = 4) or one row repeated (s = 0) as the w, x, y, z vectors. */
static inline T512 void load_rows(const double *p, size_t s, V *w, V *x, V *y, V *z)
{
    if (s == 0) {
        *w = SET1(p[0]), *x = SET1(p[1]), *y = SET1(p[2]), *z = SET1(p[3]);
        return;
    }
    const V r01 = _mm512_loadu_pd(p), r23 = _mm512_loadu_pd(p + 8);
    const V r45 = _mm512_loadu_pd(p + 16), r67 = _mm512_loadu_pd(p + 24);
    const V t0 = _mm512_unpacklo_pd(r01, r23), t1 = _mm512_unpackhi_pd(r01, r23);
    const V t2 = _mm512_unpacklo_pd(r45, r67), t3 = _mm512_unpackhi_pd(r45, r67);
    *w = _mm512_shuffle_f64x2(t0, t2, 0x88);
    *y = _mm512_shuffle_f64x2(t0, t2, 0xDD);
    *x = _mm512_shuffle_f64x2(t1, t3, 0x88);
    *z = _mm512_shuffle_f64x2(t1, t3, 0xDD);
}

/* Rows 2j and 2j + 1 of a group (s = 4), or the one row twice (s = 0). */
static inline T512 V row_pair(const double *p, size_t s, int j)
{
    return s ? _mm512_loadu_pd(p + 8 * j) : _mm512_broadcast_f64x4(_mm256_loadu_pd(p));
}

/* gk_odd_series(x, c, n), with fused multiply-adds. */
static inline T512 V odd_series(V x, const double *c, int n)
{
    const V z = MUL(x, x);
    V p = SET1(c[0]);
    for (int k = 1; k < n; k++)
        p = FMA(p, z, SET1(c[k]));
    return FMA(MUL(x, z), p, x);
}

/* gk_sin_pio2_short(r), |r| <= pi/2. */
static inline T512 V sin_pio2(V r)
{
    return odd_series(r, gk_sin_pio2_short_p, 8);
}

/* gk_sin(x) for |x| <= GK_TRIG_MAX: reduced by the nearest k pi, the sign of odd k. */
static inline T512 V sin_reduced(V x)
{
    const V shifter = SET1(6755399441055744.0);
    const V ks = FMA(x, SET1(0.5 * GK_2_OVER_PI), shifter); /* k in the low mantissa bits */
    const V k = SUB(ks, shifter);
    const V r = FNMA(k, SET1(2.0 * GK_PIO2_LO), FNMA(k, SET1(2.0 * GK_PIO2_HI), x));
    const __mmask8 odd = _mm512_test_epi64_mask(AS_I(ks), _mm512_set1_epi64(1));
    const V v = sin_pio2(r);
    return _mm512_mask_sub_pd(v, odd, _mm512_setzero_pd(), v);
}

/* gk_atan_pio16(u), |u| <= tan(pi/16). */
static inline T512 V atan_pio16(V u)
{
    return odd_series(u, gk_atan_pio16_p, 7);
}

typedef struct {
    __mmask8 bad, zero, irregular;
} GroupFlags;

/* The row of a group that each lane holds (load_rows' order; its own inverse, so as a
 * permutation index it also takes row order to lane order). */
static const long long row_of_lane[8] = {0, 2, 1, 3, 4, 6, 5, 7};

/* `groups` groups of 8 rows from row 0 of the pointers (constant `groups`, s0, s1, st at
 * each call: the compiler specialises). */
static inline __attribute__((always_inline)) T512 GroupFlags
slerp_groups(const double *restrict q0, size_t s0, const double *restrict q1, size_t s1,
             const double *restrict t, size_t st, double threshold, double *restrict out,
             __mmask8 *restrict marks, const int groups)
{
#define EACH for (int g = 0; g < groups; g++)
    const V one = SET1(1.0), half = SET1(0.5), sign = SET1(-0.0);
    const __m512i order = _mm512_loadu_si512(row_of_lane); /* t in row order -> lanes */
    GroupFlags f = {0, 0, 0};
    V tt[GROUPS], X[GROUPS], Y[GROUPS], i0[GROUPS], i1[GROUPS]; /* i0, i1: 1 / (2 s0), 1 / (2 s1) */
    __mmask8 neg[GROUPS], unit[GROUPS], flagged[GROUPS], outside = 0;
    EACH {
        const V tv = st ? _mm512_permutexvar_pd(order, _mm512_loadu_pd(t + 8 * g)) : SET1(t[0]);
        tt[g] = tv;
        f.bad |= ~CMP(_mm512_abs_pd(tv), SET1(GK_TRIG_MAX), _CMP_LE_OQ);
        outside |= ~(CMP(tv, _mm512_setzero_pd(), _CMP_GE_OQ) & CMP(tv, one, _CMP_LE_OQ));
        flagged[g] = CMP(tv, _mm512_setzero_pd(), _CMP_EQ_OQ) | CMP(tv, one, _CMP_EQ_OQ);
    }
    /* Every load first (they may miss in cache: issued together, their misses overlap). */
    V aw[GROUPS], ax[GROUPS], ay[GROUPS], az[GROUPS], bw[GROUPS], bx[GROUPS], by[GROUPS], bz[GROUPS];
    EACH load_rows(q0 + 8 * s0 * g, s0, &aw[g], &ax[g], &ay[g], &az[g]);
    EACH load_rows(q1 + 8 * s1 * g, s1, &bw[g], &bx[g], &by[g], &bz[g]);
    EACH {
        const V sw = ADD(bw[g], aw[g]), sx = ADD(bx[g], ax[g]), sy = ADD(by[g], ay[g]), sz = ADD(bz[g], az[g]);
        const V dw = SUB(bw[g], aw[g]), dx = SUB(bx[g], ax[g]), dy = SUB(by[g], ay[g]), dz = SUB(bz[g], az[g]);
        const V p = FMA(sz, sz, FMA(sy, sy, FMA(sx, sx, MUL(sw, sw))));
        const V q = FMA(dz, dz, FMA(dy, dy, FMA(dx, dx, MUL(dw, dw))));
        const V r = FMA(sz, dz, FMA(sy, dy, FMA(sx, dx, MUL(sw, dw))));
        const V h = MUL(half, r);
        const V pq = ADD(p, q);
        const V sigma = FMS(SET1(0.25), pq, one);
        /* The shortest-arc sign: that of p - q = 4 a.b, unless |p - q| is within 2^-45
         * (p + q) of 0, where rounding could give it another sign than the reference's
         * a.b (whose error is below 2^-51 (p + q)); there, in its rare groups, the
         * reference's own a.b, unfused and in its order, decides. */
        neg[g] = CMP(p, q, _CMP_LT_OQ);
        const __mmask8 near = CMP(_mm512_abs_pd(SUB(p, q)), MUL(SET1(0x1p-45), pq), _CMP_LE_OQ);
        if (near) {
            const V dot = ADD(ADD(ADD(MUL(aw[g], bw[g]), MUL(ax[g], bx[g])), MUL(ay[g], by[g])), MUL(az[g], bz[g]));
            neg[g] = (neg[g] & ~near) | (near & CMP(dot, _mm512_setzero_pd(), _CMP_LT_OQ));
        }
        X[g] = FNMA(h, h, _mm512_mask_mov_pd(q, neg[g], p));
        Y[g] = FNMA(h, h, _mm512_mask_mov_pd(p, neg[g], q));
        /* 1 / (2 s0) = (1 - e0 / 2) / 2, e0 = sigma - h, and 1 / (2 s1) likewise */
        const V c0 = FNMA(SET1(0.25), sigma, half);
        i0[g] = FMA(SET1(0.25), h, c0);
        i1[g] = FNMA(SET1(0.25), h, c0);
        unit[g] = CMP(ADD(_mm512_abs_pd(sigma), _mm512_abs_pd(h)), SET1(SLERP_UNIT_TOL), _CMP_LT_OQ);
    }
    __mmask8 all_unit = 0xFF;
    EACH all_unit &= unit[g];
    if (all_unit != 0xFF) {
        /* Rows off the unit series (and NaN, zero, huge): the portable pass's sequence. */
        EACH {
            const __mmask8 m = (__mmask8)~unit[g];
            if (!m)
                continue;
            V aw, ax, ay, az, bw, bx, by, bz; /* reloaded: not kept live through the common path */
            load_rows(q0 + 8 * s0 * g, s0, &aw, &ax, &ay, &az);
            load_rows(q1 + 8 * s1 * g, s1, &bw, &bx, &by, &bz);
            const V n0 = FMA(az, az, FMA(ay, ay, FMA(ax, ax, MUL(aw, aw))));
            const V n1 = FMA(bz, bz, FMA(by, by, FMA(bx, bx, MUL(bw, bw))));
            const V dot = ADD(ADD(ADD(MUL(aw, bw), MUL(ax, bx)), MUL(ay, by)), MUL(az, bz));
            f.bad |= m & ~CMP(ADD(n0, n1), SET1(DBL_MAX), _CMP_LE_OQ);
            f.zero |= m & (CMP(n0, SET1(DBL_MIN), _CMP_LT_OQ) | CMP(n1, SET1(DBL_MIN), _CMP_LT_OQ));
            const __mmask8 in0 = CMP(n0, SET1(1e-50), _CMP_GE_OQ) & CMP(n0, SET1(1e50), _CMP_LE_OQ);
            const __mmask8 in1 = CMP(n1, SET1(1e-50), _CMP_GE_OQ) & CMP(n1, SET1(1e50), _CMP_LE_OQ);
            flagged[g] |= m & ~(in0 & in1);
            const V r0 = _mm512_sqrt_pd(n0), r1 = _mm512_sqrt_pd(n1);
            const V g0 = _mm512_mask_sub_pd(r0, neg[g], _mm512_setzero_pd(), r0); /* g s0 */
            const V dw = FMS(g0, bw, MUL(r1, aw)), dx = FMS(g0, bx, MUL(r1, ax));
            const V dy = FMS(g0, by, MUL(r1, ay)), dz = FMS(g0, bz, MUL(r1, az));
            const V dd = FMA(dz, dz, FMA(dy, dy, FMA(dx, dx, MUL(dw, dw))));
            const V ss = MUL(SET1(2.0), FMA(MUL(r0, r1), _mm512_abs_pd(dot), MUL(n0, n1)));
            X[g] = _mm512_mask_mov_pd(X[g], m, dd);
            Y[g] = _mm512_mask_mov_pd(Y[g], m, ss);
            i0[g] = _mm512_mask_div_pd(i0[g], m, half, r0);
            i1[g] = _mm512_mask_div_pd(i1[g], m, half, r1);
        }
    }
    V phi[GROUPS], k[GROUPS];
    EACH {
        const V m = _mm512_sqrt_pd(MUL(X[g], Y[g]));
        /* atan(m / Y) = atan(c) + atan((m - c Y) / (Y + c m)), c the nearest of 0,
         * tan(pi/8), 1 (boundaries tan(pi/16), tan(3 pi/16)); |u| <= tan(pi/16). */
        const __mmask8 k1 = CMP(m, MUL(SET1(0.198912367379658), Y[g]), _CMP_GT_OQ);
        const __mmask8 k2 = CMP(m, MUL(SET1(0.6681786379192989), Y[g]), _CMP_GT_OQ);
        const V c = _mm512_mask_mov_pd(_mm512_maskz_mov_pd(k1, SET1(0.41421356237309503)), k2, one);
        const V ac = _mm512_mask_mov_pd(_mm512_maskz_mov_pd(k1, SET1(0.39269908169872414)), k2,
                                        SET1(0.7853981633974483));
        const V D = FMA(c, m, Y[g]);
        const V R = _mm512_div_pd(one, MUL(D, m));
        const V u = MUL(MUL(FNMA(c, Y[g], m), m), R);
        phi[g] = ADD(ac, atan_pio16(u));
        k[g] = MUL(MUL(ADD(X[g], Y[g]), D), R); /* 2 / sin theta (i0, i1 hold the halves) */
        flagged[g] |= CMP(phi[g], SET1(0.5 * threshold), _CMP_NGE_UQ);
    }
    V w0[GROUPS], w1[GROUPS];
    if (!outside) {
        EACH {
            const V t2 = ADD(tt[g], tt[g]);
            w0[g] = sin_pio2(MUL(SUB(SET1(2.0), t2), phi[g]));
            w1[g] = sin_pio2(MUL(t2, phi[g]));
        }
    } else {
        EACH {
            const V t2 = ADD(tt[g], tt[g]);
            w0[g] = sin_reduced(MUL(SUB(SET1(2.0), t2), phi[g]));
            w1[g] = sin_reduced(MUL(t2, phi[g]));
        }
    }
    EACH {
        const V v0 = MUL(w0[g], MUL(k[g], i0[g]));
        const __m512i w1k = AS_I(MUL(w1[g], MUL(k[g], i1[g])));
        const V v1 = AS_D(_mm512_mask_xor_epi64(w1k, neg[g], w1k, AS_I(sign))); /* g w1 */
        /* lane of rows (0, 1), (2, 3), (4, 5), (6, 7) in the group's lane order */
        const __m512i spread[4] = {_mm512_set_epi64(2, 2, 2, 2, 0, 0, 0, 0), _mm512_set_epi64(3, 3, 3, 3, 1, 1, 1, 1),
                                   _mm512_set_epi64(6, 6, 6, 6, 4, 4, 4, 4), _mm512_set_epi64(7, 7, 7, 7, 5, 5, 5, 5)};
        const double *a = q0 + 8 * s0 * g, *b = q1 + 8 * s1 * g;
        double *o = out + 32 * g;
        for (int j = 0; j < 4; j++)
            _mm512_storeu_pd(o + 8 * j, FMA(_mm512_permutexvar_pd(spread[j], v1), row_pair(b, s1, j),
                                            MUL(_mm512_permutexvar_pd(spread[j], v0), row_pair(a, s0, j))));
    }
    EACH {
        f.irregular |= flagged[g];
        marks[g] = flagged[g];
    }
    return f;
#undef EACH
}

#define SLERP_GROUPS(G)                                                                       \
    (s0 == 4 && s1 == 4                                                                       \
         ? (st ? slerp_groups(a, 4, b, 4, tp, 1, threshold, o, ir, G)                    \
               : slerp_groups(a, 4, b, 4, tp, 0, threshold, o, ir, G))                   \
         : slerp_groups(a, s0, b, s1, tp, st, threshold, o, ir, G))

T512 GkSlerpFlags gk_slerp_fast_avx512(const double *q0, size_t s0, const double *q1, size_t s1,
                                       const double *t, size_t st, double threshold, double *out,
                                       double *irr, size_t n)
{
    __mmask8 bad = 0, zero = 0, irregular = 0;
    /* Flagged lanes per group, spread into irr only for a block that has any. */
    __mmask8 marks[GK_SLERP_BLOCK / 8 + 1];
    size_t i = 0;
    /* GROUPS groups at a time, then single groups, then the padded last rows. */
    for (int pass = 0; pass < 2; pass++) {
        const size_t width = pass == 0 ? GROUPS : 1;
        for (; i + 8 * width <= n; i += 8 * width) {
            const double *a = q0 + i * s0, *b = q1 + i * s1, *tp = t + i * st;
            double *o = out + 4 * i;
            __mmask8 *ir = marks + i / 8;
            const GroupFlags f = pass == 0 ? SLERP_GROUPS(GROUPS) : SLERP_GROUPS(1);
            bad |= f.bad, zero |= f.zero, irregular |= f.irregular;
        }
    }
    if (i < n) {
        /* The last rows, padded to a group by a regular unit pair: the same lane
         * arithmetic, so the same bits as in a full group; the padding's flags dropped. */
        const size_t m = n - i;
        double a[32], b[32], tp[8], o[32];
        for (size_t j = 0; j < 8; j++) {
            const double *qa = j < m ? q0 + (i + j) * s0 : NULL, *qb = j < m ? q1 + (i + j) * s1 : NULL;
            for (int c = 0; c < 4; c++) {
                a[4 * j + c] = qa ? qa[c] : (c == 0 ? 1.0 : 0.0);
                b[4 * j + c] = qb ? qb[c] : (c == 0 ? 0.6 : c == 1 ? 0.8 : 0.0);
            }
            tp[j] = j < m ? t[(i + j) * st] : 0.5;
        }
        const GroupFlags f = slerp_groups(a, 4, b, 4, tp, 1, threshold, o, marks + i / 8, 1);
        __mmask8 valid = 0;
        for (int j = 0; j < 8; j++)
            valid |= (__mmask8)(((size_t)row_of_lane[j] < m) << j);
        bad |= f.bad & valid, zero |= f.zero & valid, irregular |= f.irregular & valid;
        marks[i / 8] &= valid;
        memcpy(out + 4 * i, o, 4 * m * sizeof *o);
    }
    if (irregular) {
        memset(irr, 0, n * sizeof *irr);
        for (size_t g = 0; g < (n + 7) / 8; g++)
            for (int j = 0; j < 8; j++)
                if (marks[g] >> j & 1)
                    irr[8 * g + row_of_lane[j]] = 1.0;
    }
    GkSlerpFlags r = {bad != 0, zero != 0, irregular != 0, 0};
    return r;
}

#endif /* GK_HAVE_SLERP_AVX512 */
