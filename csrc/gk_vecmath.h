/* Branch-free sin, cos and atan2 that compilers vectorise inside the batch kernels.
 *
 * libm's functions are scalar calls, which caps a kernel like slerp at ~150 ns per row;
 * these are straight-line polynomial code (selects instead of branches) so a loop over
 * rows becomes SIMD code. Accuracy: a few ulps (tests/ccore compare the kernels with the
 * numpy reference), over the argument ranges stated; outside them the callers flag the
 * row and leave it to the Python reference.
 *
 * Method (textbook, e.g. J.-M. Muller, "Elementary Functions", 3rd ed., 2016):
 *  - sin/cos: Cody-Waite reduction by k pi/2 with a two-part pi/2 (fdlibm's split, the
 *    first part has 33 significant bits so k pi/2_hi is exact for |k| < 2^20), then the
 *    Taylor series on |r| <= pi/4 to r^17 / r^18 (truncation < 1e-19 relative);
 *  - sin alone: reduction by k pi, one odd Taylor polynomial to r^23 on |r| <= pi/2;
 *    gk_sin_pio2_short is a fitted degree-17 polynomial on the same range, as accurate
 *    (< 2 ulp) with three terms fewer, for the slerp kernel's two sines per row;
 *  - atan2: fold to r = min/max in [0, 1], pick the nearest c = tan(k pi/16), k = 0..4,
 *    atan(r) = atan(c) + atan(u) with u = (num - c den)/(den + c num) (one division),
 *    |u| <= tan(pi/32), Taylor to u^15 (truncation < 1e-17 relative), then unfold;
 *    gk_atan_pio16 is a fitted degree-15 polynomial on twice that range, |u| <=
 *    tan(pi/16), for reductions on 3 nodes tan(k pi/8) (slerp's half angle).
 * The fitted polynomials minimise the maximum relative error (Lawson-weighted least
 * squares on Chebyshev nodes in long double); their worst cases were measured on dense
 * grids against long double sin / atan, in double evaluation with these coefficients.
 */
#ifndef GK_VECMATH_H
#define GK_VECMATH_H

#include <math.h>

#define GK_PIO2_HI 1.57079632673412561417e+00 /* first 33 bits of pi/2 */
#define GK_PIO2_LO 6.07710050650619224932e-11 /* pi/2 - GK_PIO2_HI */
#define GK_PIO2    1.5707963267948966
#define GK_PIO2_TAIL 6.123233995736766e-17    /* pi/2 - GK_PIO2 */
#define GK_PI_D    3.141592653589793
#define GK_PI_TAIL 1.2246467991473532e-16     /* pi - GK_PI_D */
#define GK_2_OVER_PI 0.6366197723675814

/* Largest |x| the sin/cos reduction handles (k pi/2_hi stays exact). */
#define GK_TRIG_MAX 1.0e5

/* x + x^3 P(x^2), P's n coefficients c[] highest degree first (Horner): the form of every
 * odd series below. Inlined with a constant n, the loop unrolls into the same code as
 * the series written out. */
static inline double gk_odd_series(double x, const double *c, int n)
{
    const double z = x * x;
    double p = c[0];
    for (int k = 1; k < n; k++)
        p = p * z + c[k];
    return x + x * z * p;
}

/* Taylor coefficients of sin after r, highest first: 1/23! down to -1/3!. The pi/4
 * kernel takes the last 8 of them (to 1/17!), the pi/2 one all 11. */
static const double gk_sin_taylor_p[11] = {
    -3.868170170630684e-23,  /* -1/23! */
    1.9572941063391263e-20,  /* 1/21! */
    -8.22063524662433e-18,   /* -1/19! */
    2.8114572543455206e-15,  /* 1/17! */
    -7.647163731819816e-13,  /* -1/15! */
    1.6059043836821613e-10,  /* 1/13! */
    -2.505210838544172e-08,  /* -1/11! */
    2.7557319223985893e-06,  /* 1/9! */
    -0.0001984126984126984,  /* -1/7! */
    0.008333333333333333,    /* 1/5! */
    -0.16666666666666666};   /* -1/3! */

/* sin(r), cos(r) for |r| <= pi/4 (Taylor; coefficients 1/n!). */
static inline double gk_sin_kernel(double r)
{
    return gk_odd_series(r, gk_sin_taylor_p + 3, 8);
}

static inline double gk_cos_kernel(double r)
{
    const double z = r * r;
    double p = 1.5619206968586225e-16;           /* 1/18! */
    p = p * z - 4.779477332387385e-14;           /* -1/16! */
    p = p * z + 1.1470745597729725e-11;          /* 1/14! */
    p = p * z - 2.08767569878681e-09;            /* -1/12! */
    p = p * z + 2.755731922398589e-07;           /* 1/10! */
    p = p * z - 2.48015873015873e-05;            /* -1/8! */
    p = p * z + 0.001388888888888889;            /* 1/6! */
    p = p * z - 0.041666666666666664;            /* -1/4! */
    /* 1 - z/2 + z^2 p, with the large terms summed last. */
    const double hz = 0.5 * z;
    const double w = 1.0 - hz;
    return w + (((1.0 - w) - hz) + z * z * -p);
}

/* sin and cos of x, |x| <= GK_TRIG_MAX. */
static inline void gk_sincos(double x, double *s, double *c)
{
    /* Round to nearest by the 1.5 * 2^52 shifter: exact for |x 2/pi| < 2^51, and plain
     * adds vectorise where nearbyint() would be a library call. */
    const double shifter = 6755399441055744.0;
    const double k = (x * GK_2_OVER_PI + shifter) - shifter;
    const double r = (x - k * GK_PIO2_HI) - k * GK_PIO2_LO;
    const double sr = gk_sin_kernel(r), cr = gk_cos_kernel(r);
    /* quadrant q = k mod 4: (sin, cos) = (s, c), (c, -s), (-s, -c), (-c, s) */
    const int q = (int)k & 3;
    const double s0 = (q & 1) ? cr : sr;
    const double c0 = (q & 1) ? sr : cr;
    *s = (q & 2) ? -s0 : s0;
    *c = ((q + 1) & 2) ? -c0 : c0;
}

/* sin(r) for |r| <= pi/2 (+ rounding): one odd Taylor polynomial to r^23 (truncation
 * < 1e-20). */
static inline double gk_sin_pio2(double r)
{
    return gk_odd_series(r, gk_sin_taylor_p, 11);
}

/* sin(r) for |r| <= pi/2 (+ 0.1 %): r + r^3 P(r^2), P of degree 7 fitted for least
 * maximum relative error (Lawson-weighted least squares on Chebyshev nodes, in long
 * double): 1.75 ulp worst case measured in double evaluation, as gk_sin_pio2's Taylor
 * polynomial to r^23 (1.92 ulp), with three fewer terms. */
/* Coefficients of P, highest degree first (shared with the AVX-512 slerp pass). */
static const double gk_sin_pio2_short_p[8] = {
    2.7211046001069285e-15, -7.6429853103234209e-13, 1.6058939485061806e-10,
    -2.5052106868662839e-08, 2.7557319211093572e-06, -0.00019841269841208961,
    0.0083333333333331927, -0.16666666666666666};

static inline double gk_sin_pio2_short(double r)
{
    return gk_odd_series(r, gk_sin_pio2_short_p, 8);
}

/* sin(x), |x| <= GK_TRIG_MAX: reduction by k pi (not k pi/2) to |r| <= pi/2, where
 * gk_sin_pio2 serves, instead of a sin and a cos kernel and a select: about half the
 * work of gk_sincos when only sin is wanted. */
static inline double gk_sin(double x)
{
    const double shifter = 6755399441055744.0;
    const double k = (x * (0.5 * GK_2_OVER_PI) + shifter) - shifter;
    const double r = (x - k * (2.0 * GK_PIO2_HI)) - k * (2.0 * GK_PIO2_LO);
    const double v = gk_sin_pio2(r);
    return ((int)k & 1) ? -v : v;
}

#define GK_TAN_PI_32 0.09849140335716425 /* tan(pi/32): gk_atan_kernel's range */

/* atan(u) for |u| <= tan(pi/32) ~ 0.0985 (Taylor to u^15). */
static const double gk_atan_kernel_p[7] = {-1.0 / 15.0, 1.0 / 13.0, -1.0 / 11.0, 1.0 / 9.0,
                                           -1.0 / 7.0, 1.0 / 5.0, -1.0 / 3.0};

static inline double gk_atan_kernel(double u)
{
    return gk_odd_series(u, gk_atan_kernel_p, 7);
}

/* atan2(y, x) for an angle within pi/32 of 0 (x > 0, |y| <= tan(pi/32) x): the series
 * alone, one division and no folding; stores it in *a and returns 1. Otherwise returns
 * 0 and the caller takes gk_atan2. For angles that are small most of the time, such as
 * a converged filter's innovation. */
static inline int gk_atan2_near_zero(double y, double x, double *a)
{
    if (!(x > 0.0 && fabs(y) <= GK_TAN_PI_32 * x))
        return 0;
    *a = gk_atan_kernel(y / x);
    return 1;
}

/* atan(u) for |u| <= tan(pi/16) ~ 0.199 (+ 1 %): u + u^3 P(u^2), P of degree 6 fitted for
 * least maximum relative error (as gk_sin_pio2_short). Twice gk_atan_kernel's range with
 * as many terms: a reduction needs 3 nodes tan(k pi/8) instead of 5; atan(c_k) + this is
 * within 1.72 ulp of atan over [0, 1] (gk_atan_kernel with 5 nodes: 2.07). */
/* Coefficients of P, highest degree first (shared with the AVX-512 slerp pass). */
static const double gk_atan_pio16_p[7] = {
    -0.058017512769052315, 0.076378905291847016, -0.090891096763990958, 0.11111078233694452,
    -0.14285713963654145, 0.1999999999850248, -0.33333333333330978};

static inline double gk_atan_pio16(double u)
{
    return gk_odd_series(u, gk_atan_pio16_p, 7);
}

/* atan2(y, x) for finite y, x (C99 Annex F values at zeros and signed zeros). */
static inline double gk_atan2(double y, double x)
{
    const double ax = fabs(x), ay = fabs(y);
    const int swap = ay > ax;
    const double num = swap ? ax : ay, den = swap ? ay : ax;
    /* r = num / den in [0, 1]; nearest node c_k = tan(k pi/16) by the midpoints. */
    /* Node by r = num/den against the midpoints, compared as num > m den (no division;
     * rounding near a midpoint only picks the neighbour node, equally accurate). */
    double c = 0.0, ac = 0.0;
    c = num > GK_TAN_PI_32 * den ? 0.198912367379658 : c;    /* tan(pi/16) */
    ac = num > GK_TAN_PI_32 * den ? 0.19634954084936207 : ac; /* atan of it */
    c = num > 0.3033466836073424 * den ? 0.41421356237309503 : c;   /* tan(2 pi/16) */
    ac = num > 0.3033466836073424 * den ? 0.39269908169872414 : ac;
    c = num > 0.5345111359507916 * den ? 0.6681786379192989 : c;    /* tan(3 pi/16) */
    ac = num > 0.5345111359507916 * den ? 0.5890486225480862 : ac;
    c = num > 0.8206787908286602 * den ? 1.0 : c;                   /* tan(pi/4) */
    ac = num > 0.8206787908286602 * den ? 0.7853981633974483 : ac;
    const double dd = den + c * num;
    const double u = (num - c * den) / (dd > 0.0 ? dd : 1.0);
    double a = ac + gk_atan_kernel(u);
    a = swap ? (GK_PIO2 - a) + GK_PIO2_TAIL : a;
    a = copysign(1.0, x) < 0.0 ? (GK_PI_D - a) + GK_PI_TAIL : a; /* x < 0, or x = -0 */
    return copysign(a, y);
}

#endif /* GK_VECMATH_H */
