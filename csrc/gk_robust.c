#include "gk_robust.h"

#include "gk_vecmath.h"

#include <math.h>
#include <string.h>

#define GK_PI 3.141592653589793
/* robust.py DT_TOLERANCE and TRAPEZOID_PERIODS. */
#define GK_DT_TOLERANCE 1e-6
#define GK_TRAPEZOID_PERIODS 1.5
/* Gap restart (robust.py: GAP_RESTART_TAUS, GAP_HOLD_TAUS, GAP_PRIOR_TIME). */
#define GK_GAP_RESTART_TAUS 1.0
#define GK_GAP_HOLD_TAUS 2.0
#define GK_GAP_PRIOR_TIME 1.0

#if defined(__GNUC__)
#define GK_UNLIKELY(x) __builtin_expect(!!(x), 0)
#else
#define GK_UNLIKELY(x) (x)
#endif

void gk_robust_settings_from_array(GkRobustSettings *s, const double *v)
{
    /* The struct is GK_ROBUST_SETTINGS_COUNT doubles in field order. */
    memcpy(s, v, sizeof(*s));
}

/* ---------------------------------------------------------------- low-pass */

/* Butterworth 2nd order with cutoff sqrt(2) / (2 pi tau): y'' = w^2 (u - y) - sqrt(2) w y',
 * w = sqrt(2) / tau, analogue poles (-1 +- j)/tau, an exp(-t/tau) envelope. Discretised by
 * the trapezoidal rule (bilinear transform) on the physical state (y, y'), w pre-warped
 * at the cutoff, so the step may change between samples and tau stays a time (robust.py
 * _LowPass, the same operations in the same order). The trapezoidal step solved for
 * the new rate: v1 = kv (u0 + u1 - 2 y0) + cv v0, y1 = y0 + (h/2) (v0 + v1). */
static void lowpass_set_step(GkLowPass *lp, double h)
{
    if (h == lp->h)
        return;
    lp->h = h;
    /* Pre-warp held at pi/4 (w = 2/h) for steps longer than pi tau / (2 sqrt 2): past
     * pi/2 the tangent turns negative and would undamp the step (robust.py). */
    const double x = 0.5 * sqrt(2.0) / lp->tau * h;
    const double w = 2.0 / h * tan(x < 0.25 * GK_PI ? x : 0.25 * GK_PI);
    const double a = 0.5 * h;
    const double zw = sqrt(2.0) * w;
    const double aw2 = a * w * w;
    const double d = 1.0 + a * zw + a * aw2;
    lp->half = a;
    lp->kv = aw2 / d;
    lp->cv = (1.0 - a * zw - a * aw2) / d;
}

/* dst takes src's coefficients, for filters of the same tau (one tan instead of two). */
static inline void lowpass_copy_step(GkLowPass *dst, const GkLowPass *src)
{
    dst->h = src->h;
    dst->half = src->half;
    dst->kv = src->kv;
    dst->cv = src->cv;
}

static void lowpass_init(GkLowPass *lp, double tau, double dt)
{
    lp->tau = tau;
    lp->h = 0.0;
    lowpass_set_step(lp, dt);
    memset(lp->y, 0, sizeof lp->y);
    memset(lp->v, 0, sizeof lp->v);
    memset(lp->u, 0, sizeof lp->u);
    lp->ready = false;
}

/* Filter one sample of n channels; the first sample sets the steady state for a
 * constant input equal to it (no start-up transient). Returns the outputs. Inlined at
 * each call with its constant n, so the channel loop unrolls into SIMD code. */
static GK_ALWAYS_INLINE const double *lowpass_step(GkLowPass *restrict lp, const double *restrict x, int n)
{
    if (!lp->ready) {
        for (int i = 0; i < n; i++) {
            lp->y[i] = x[i];
            lp->v[i] = 0.0;
            lp->u[i] = x[i];
        }
        lp->ready = true;
        return lp->y;
    }
    const double a = lp->half, kv = lp->kv, cv = lp->cv;
    for (int i = 0; i < n; i++) {
        const double yi = lp->y[i], vi = lp->v[i];
        const double vn = kv * ((lp->u[i] + x[i]) - 2.0 * yi) + cv * vi;
        lp->y[i] = yi + a * (vi + vn);
        lp->v[i] = vn;
        lp->u[i] = x[i];
    }
    return lp->y;
}

/* ---------------------------------------------------------------- small helpers */

static inline GkQuaternion qmul(double aw, double ax, double ay, double az, double bw, double bx,
                                double by, double bz)
{
    return gk_quat_multiply((GkQuaternion){aw, ax, ay, az}, (GkQuaternion){bw, bx, by, bz});
}

/* (aw, ax, ay, 0) * b: a rotation about a horizontal axis, without the zero terms (a
 * literal 0.0 * x is still computed under IEEE rules, so it is left out by hand). */
static inline GkQuaternion qmul_horizontal(double aw, double ax, double ay, GkQuaternion b)
{
    GkQuaternion r;
    r.w = aw * b.w - ax * b.x - ay * b.y;
    r.x = aw * b.x + ax * b.w + ay * b.z;
    r.y = aw * b.y - ax * b.z + ay * b.w;
    r.z = aw * b.z + ax * b.y - ay * b.x;
    return r;
}

/* (aw, 0, 0, az) * b: a rotation about the vertical. */
static inline GkQuaternion qmul_vertical(double aw, double az, GkQuaternion b)
{
    GkQuaternion r;
    r.w = aw * b.w - az * b.z;
    r.x = aw * b.x - az * b.y;
    r.y = aw * b.y + az * b.x;
    r.z = aw * b.z + az * b.w;
    return r;
}

/* Python's float `a % m` for m > 0: the result takes the sign of m. */
static inline double py_mod(double a, double m)
{
    double r = fmod(a, m);
    if (r != 0.0) {
        if ((m < 0.0) != (r < 0.0))
            r += m;
    } else {
        r = copysign(0.0, m);
    }
    return r;
}

/* Angle wrapped to [-pi, pi). Inside the range the remainder is its argument, so the
 * fmod() call is only made outside it (same result either way). */
static inline double wrap(double a)
{
    const double x = a + GK_PI;
    if (x >= 0.0 && x < 2.0 * GK_PI)
        return x - GK_PI;
    return py_mod(x, 2.0 * GK_PI) - GK_PI;
}

/* 1 - exp(-dt / tau), from the cache when dt is the one it holds. */
static inline double gain(GkGain *g, double dt, double tau)
{
    if (g->dt != dt) {
        g->dt = dt;
        g->value = 1.0 - exp(-dt / tau);
    }
    return g->value;
}

static inline double py_max(double a, double b) /* Python max(a, b) */
{
    return b > a ? b : a;
}

static inline double py_min(double a, double b) /* Python min(a, b) */
{
    return b < a ? b : a;
}

static void inv3(const double m[9], double out[9])
{
    const double a = m[0], b = m[1], c = m[2], d = m[3], e = m[4], f = m[5], g = m[6], h = m[7], i = m[8];
    const double A = e * i - f * h, B = -(d * i - f * g), C = d * h - e * g;
    const double det = a * A + b * B + c * C;
    const double inv = 1.0 / det;
    out[0] = A * inv, out[1] = -(b * i - c * h) * inv, out[2] = (b * f - c * e) * inv;
    out[3] = B * inv, out[4] = (a * i - c * g) * inv, out[5] = -(a * f - c * d) * inv;
    out[6] = C * inv, out[7] = -(a * h - b * g) * inv, out[8] = (a * e - b * d) * inv;
}

/* ---------------------------------------------------------------- state */

/* robust.py _restart_bias_window: discard the motion-bias window (sums and time). */
static void restart_bias_window(GkRobust *f)
{
    memset(f->win, 0, sizeof f->win);
    f->win_t = 0.0;
    f->win_w2 = 0.0;
}

void gk_robust_init(GkRobust *f, const GkRobustSettings *settings, double dt, double max_dt)
{
    memset(f, 0, sizeof(*f));
    f->settings = *settings;
    f->dt = dt;
    f->max_dt = max_dt;
    const GkRobustSettings *p = &f->settings;
    f->rest_th_gyr2 = pow(p->rest_th_gyr, 2.0);
    f->rest_th_acc2 = pow(p->rest_th_acc, 2.0);
    f->rest_th_gyr_abs2 = pow(p->rest_th_gyr_abs, 2.0);
    f->bias_sigma_init2 = pow(p->bias_sigma_init, 2.0);
    f->bias_sigma_rest2 = pow(p->bias_sigma_rest, 2.0);
    f->bias_sigma_motion2 = pow(p->bias_sigma_motion, 2.0);
    f->bias_rate_noise2 = pow(p->bias_rate_noise, 2.0);
    f->mag_new_min_gyr2 = pow(p->mag_new_min_gyr, 2.0);
    f->gyro_scale_sigma2 = pow(p->gyro_scale_sigma, 2.0);
    gk_robust_reset(f);
}

void gk_robust_reset(GkRobust *f)
{
    const GkRobustSettings *p = &f->settings;
    const double dt = f->dt;
    f->initialised = false;
    f->dt_c = dt;
    f->has_g_prev = false;
    memset(f->g_prev, 0, sizeof f->g_prev);
    f->qg = GK_QUAT_IDENTITY;
    f->qa = GK_QUAT_IDENTITY;
    lowpass_init(&f->acc_lp, p->tau_acc, dt);
    f->gap_n = 0;
    memset(f->gap_mean, 0, sizeof f->gap_mean);
    f->gap_time = 0.0;
    f->gap_hold = 0.0;
    f->lead_x = 0.0;
    f->lead_y = 0.0;
    f->delta = 0.0;
    f->mag_n = 0;
    memset(f->bias, 0, sizeof f->bias);
    memset(f->scale, 0, sizeof f->scale);
    memset(f->err_cov, 0, sizeof f->err_cov);
    f->err_cov[0] = f->err_cov[7] = f->err_cov[14] = f->bias_sigma_init2;
    f->err_cov[21] = f->err_cov[28] = f->err_cov[35] = f->gyro_scale_sigma2;
    lowpass_init(&f->rb_lp, p->tau_acc, dt);
    restart_bias_window(f);
    lowpass_init(&f->rest_lp, p->rest_tau, dt);
    f->rest_time = 0.0;
    f->at_rest = false;
    lowpass_init(&f->magcur_lp, p->mag_current_tau, dt);
    f->mag_ref_norm = 0.0;
    f->mag_ref_dip = 0.0;
    f->mag_ref_valid = false;
    f->mag_cand_norm = -1.0;
    f->mag_cand_dip = 0.0;
    f->mag_cand_time = 0.0;
    f->mag_undisturbed = false;
    f->mag_reject_time = 0.0;
    f->mag_match_time = 0.0;
    f->mag_was_disturbed = false;
    f->hi_active = false;
    memset(f->hi, 0, sizeof f->hi);
    f->hi_var = 0.0;
    f->hi_time = 0.0;
    f->mag_row_valid = false;
    memset(f->mag_row, 0, sizeof f->mag_row);
    f->mag_row_q6 = GK_QUAT_IDENTITY;
    f->q6 = GK_QUAT_IDENTITY;
    f->q9 = GK_QUAT_IDENTITY;
    f->has_mag = false;
    f->mag_k = 0.0;
    f->mag_k_unknown = false;
    f->mag_k_disturbed = false;
    const GkGain none = {-1.0, 0.0}; /* dt is never negative: forces the first computation */
    f->k_mag_ref = f->k_tau_mag = f->k_hard_iron = f->k_hard_iron_spread = f->k_lead = none;
    f->q9_delta = 0.0, f->q9_cos = 1.0, f->q9_sin = 0.0; /* cos, sin of 0 */
    /* no dip anchor yet: (0, 0) never passes dip_angle's test */
    f->dip_anchor = 0.0, f->dip_anchor_cos = 0.0, f->dip_anchor_sin = 0.0;
    if (f->mag_online)
        gk_mag_online_reset(&f->mag_cal);
}

void gk_robust_mag_online(GkRobust *f, bool enabled, const double *seed_hard, const double *seed_soft,
                          double seed_field, double seed_residual)
{
    f->mag_online = enabled;
    gk_mag_online_init(&f->mag_cal, seed_hard, seed_soft, seed_field, seed_residual);
    gk_robust_reset(f);
}

GkQuaternion gk_robust_quaternion(const GkRobust *f)
{
    return f->has_mag ? f->q9 : f->q6;
}

bool gk_robust_mag_disturbed(const GkRobust *f)
{
    return f->has_mag && f->mag_ref_valid && !f->mag_undisturbed;
}

/* ---------------------------------------------------------------- bias Kalman filter */

/* Copy the upper triangle of the row-major 6x6 P onto its lower one (robust.py
 * _mirror_upper6: the Kalman updates compute the upper triangle only). */
static void mirror_upper6(double P[36])
{
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < i; j++)
            P[6 * i + j] = P[6 * j + i];
}

/* The gyro error state x = (b, s) (robust.py _kf_update3 and on, same operations in
 * the same order). Direct observation y = b + v of the bias, v ~ N(0, r I). */
static void kf_update3(GkRobust *f, double y0, double y1, double y2, double r)
{
    double *P = f->err_cov, *b = f->bias, *sc = f->scale;
    const double s[9] = {P[0] + r, P[1], P[2], P[6], P[7] + r, P[8], P[12], P[13], P[14] + r};
    double si[9], k[18], top[18];
    inv3(s, si);
    const double e0 = y0 - b[0], e1 = y1 - b[1], e2 = y2 - b[2];
    for (int i = 0; i < 6; i++) {
        const double p0 = P[6 * i], p1 = P[6 * i + 1], p2 = P[6 * i + 2];
        const double k0 = p0 * si[0] + p1 * si[3] + p2 * si[6];
        const double k1 = p0 * si[1] + p1 * si[4] + p2 * si[7];
        const double k2 = p0 * si[2] + p1 * si[5] + p2 * si[8];
        k[3 * i] = k0, k[3 * i + 1] = k1, k[3 * i + 2] = k2;
        const double d = k0 * e0 + k1 * e1 + k2 * e2;
        if (i < 3)
            b[i] += d;
        else
            sc[i - 3] += d;
    }
    memcpy(top, P, sizeof top); /* P[:3, :] before the update */
    for (int i = 0; i < 6; i++)
        for (int j = i; j < 6; j++)
            P[6 * i + j] -= k[3 * i] * top[j] + k[3 * i + 1] * top[6 + j] + k[3 * i + 2] * top[12 + j];
    mirror_upper6(P);
}

/* Observation y = H x + v, H 2x6 (rows h0, h1), v ~ N(0, r I). */
static void kf_update2(GkRobust *f, const double h0[6], const double h1[6], double y0, double y1, double r)
{
    double *P = f->err_cov, *b = f->bias, *sc = f->scale;
    double a[6], c[6];
    for (int i = 0; i < 6; i++) { /* sum() in the reference starts from 0 */
        double ai = 0.0, ci = 0.0;
        for (int j = 0; j < 6; j++) {
            ai += P[6 * i + j] * h0[j];
            ci += P[6 * i + j] * h1[j];
        }
        a[i] = ai, c[i] = ci;
    }
    double s00 = 0.0, s01 = 0.0, s11 = 0.0;
    for (int j = 0; j < 6; j++) {
        s00 += h0[j] * a[j];
        s01 += h0[j] * c[j];
        s11 += h1[j] * c[j];
    }
    s00 += r;
    s11 += r;
    const double det = s00 * s11 - s01 * s01;
    if (det <= 0.0)
        return;
    const double i00 = s11 / det, i01 = -s01 / det, i11 = s00 / det;
    const double x[6] = {b[0], b[1], b[2], sc[0], sc[1], sc[2]};
    double hx0 = 0.0, hx1 = 0.0;
    for (int j = 0; j < 6; j++) {
        hx0 += h0[j] * x[j];
        hx1 += h1[j] * x[j];
    }
    const double e0 = y0 - hx0, e1 = y1 - hx1;
    for (int i = 0; i < 6; i++) {
        const double k0 = a[i] * i00 + c[i] * i01, k1 = a[i] * i01 + c[i] * i11;
        const double d = k0 * e0 + k1 * e1;
        if (i < 3)
            b[i] += d;
        else
            sc[i - 3] += d;
        for (int j = i; j < 6; j++)
            P[6 * i + j] -= k0 * a[j] + k1 * c[j];
    }
    mirror_upper6(P);
}

/* Bound the bias and scale estimates and cap their variances at bias_sigma_init^2 and
 * gyro_scale_sigma^2. */
static void clip_bias(GkRobust *f)
{
    double *b = f->bias, *sc = f->scale, *P = f->err_cov;
    const double c = f->settings.bias_clip, cs = f->settings.gyro_scale_clip;
    for (int i = 0; i < 3; i++) {
        if (b[i] > c)
            b[i] = c;
        else if (b[i] < -c)
            b[i] = -c;
        if (sc[i] > cs)
            sc[i] = cs;
        else if (sc[i] < -cs)
            sc[i] = -cs;
    }
    double d[6];
    bool capped = false;
    for (int i = 0; i < 6; i++) {
        const double v = P[7 * i], m = i < 3 ? f->bias_sigma_init2 : f->gyro_scale_sigma2;
        d[i] = 1.0;
        if (v > m) {
            /* Congruence D P D with a diagonal D keeps P symmetric positive definite. */
            d[i] = sqrt(m / v);
            capped = true;
        }
    }
    if (capped)
        for (int i = 0; i < 6; i++)
            for (int j = 0; j < 6; j++)
                P[6 * i + j] *= d[i] * d[j];
}

/* ---------------------------------------------------------------- magnetometer */

/* Track a sensor-fixed field offset h while disturbed (robust.py _hard_iron_step): the
 * sensor should read R(q9)^T m_ref; h is the low-passed difference, trusted once its
 * spread stayed small for mag_hard_iron_min_time. Returns whether the compensated field
 * passes the norm and dip tests, and that field in E' in *e (unchanged otherwise). */
static bool hard_iron_step(GkRobust *f, GkQuaternion q6, double mx, double my, double mz, GkVector *e,
                           double dt, double adv)
{
    const GkRobustSettings *p = &f->settings;
    const double n = f->mag_ref_norm, dip = f->mag_ref_dip;
    const double rx = 0.0, ry = n * cos(dip), rz = n * sin(dip);
    const GkQuaternion q9 = f->q9;
    const GkVector sv = gk_quat_rotate((GkQuaternion){q9.w, -q9.x, -q9.y, -q9.z}, (GkVector){rx, ry, rz});
    const double hx = mx - sv.x, hy = my - sv.y, hz = mz - sv.z;
    if (!f->hi_active) {
        f->hi_active = true;
        f->hi[0] = hx, f->hi[1] = hy, f->hi[2] = hz;
        f->hi_var = pow(p->mag_hard_iron_th * n, 2.0) * 4.0;
        f->hi_time = 0.0;
        return false;
    }
    double *h = f->hi;
    const double k = gain(&f->k_hard_iron, dt, p->mag_hard_iron_tau);
    h[0] += k * (hx - h[0]);
    h[1] += k * (hy - h[1]);
    h[2] += k * (hz - h[2]);
    const double dx = hx - h[0], dy = hy - h[1], dz = hz - h[2];
    const double kv = gain(&f->k_hard_iron_spread, dt, p->mag_hard_iron_spread_tau);
    f->hi_var += kv * (dx * dx + dy * dy + dz * dz - f->hi_var);
    f->hi_time += adv;
    if (f->hi_time < p->mag_hard_iron_min_time || f->hi_var > pow(p->mag_hard_iron_th * n, 2.0))
        return false;
    const GkVector c = gk_quat_rotate(q6, (GkVector){mx - h[0], my - h[1], mz - h[2]});
    const double cn = sqrt(c.x * c.x + c.y * c.y + c.z * c.z);
    if (cn < 1e-9)
        return false;
    const double cd = gk_atan2(c.z, sqrt(c.x * c.x + c.y * c.y)); /* asin(c_z / |c|) */
    const bool ok = fabs(cn - n) < p->mag_norm_th * n && fabs(cd - dip) < p->mag_dip_th;
    *e = c;
    return ok;
}

/* wrap(atan2(e_x, e_y) - delta), the reference's heading innovation, as the angle of e
 * turned by -delta about the vertical, atan2(e'_x, e'_y) (equal to rounding; cos and sin
 * of delta from the cached half-angle ones, set_q9). Once the heading has converged
 * the angle is small: then the arctangent series alone serves (gk_atan2_near_zero). */
static inline double heading_error(const GkRobust *f, double ex, double ey)
{
    const double c = f->q9_cos, s = f->q9_sin;
    const double cd = (c - s) * (c + s), sd = 2.0 * c * s;
    const double x = ex * cd - ey * sd, y = ey * cd + ex * sd;
    double a;
    return gk_atan2_near_zero(x, y, &a) ? a : gk_atan2(x, y);
}

/* asin(e_z / |e|) of the reference, the field's dip, from its vertical and horizontal
 * parts z and h >= 0: equal to atan2(z, h) (no clamp needed), and that to the anchor
 * angle alpha plus the angle of (h, z) turned by -alpha. The dip of a field changes
 * slowly, so the turned angle is small (the arctangent series alone, as in
 * heading_error) until the field moves more than pi/32 from the anchor; then gk_atan2
 * gives the dip and becomes the new anchor. Equal to rounding. */
static inline double dip_angle(GkRobust *f, double z, double h)
{
    const double c = f->dip_anchor_cos, s = f->dip_anchor_sin;
    const double x = h * c + z * s, y = z * c - h * s;
    double a;
    if (gk_atan2_near_zero(y, x, &a))
        return f->dip_anchor + a;
    const double d = gk_atan2(z, h);
    f->dip_anchor = d;
    gk_sincos(d, &f->dip_anchor_sin, &f->dip_anchor_cos);
    return d;
}

/* Feed the online calibration; false to hold heading on the gyro (the sensor has turned,
 * the calibration has not converged and the heading is set), else the field to use in
 * cal (as given until the sensor has turned: every hard iron fits it alike). */
static bool mag_online_step(GkRobust *f, double mx, double my, double mz, double gx, double gy, double gz,
                            double adv, double cal[3])
{
    GkMagOnline *c = &f->mag_cal;
    const int was = c->stage;
    double hard[3], soft[9]; /* the calibration in use */
    memcpy(hard, c->hard, sizeof hard);
    memcpy(soft, c->soft, sizeof soft);
    const bool disturbed = f->mag_ref_valid && !f->mag_undisturbed;
    gk_mag_online_step(c, mx, my, mz, gx, gy, gz, adv, disturbed);
    if (!c->converged) {
        f->mag_k_unknown = true; /* covariance hook */
        if (c->intervals > 0 && f->mag_n > 0) { /* turned (robust.py: cal.turned): hold */
            f->has_mag = true;
            return false;
        }
        cal[0] = mx, cal[1] = my, cal[2] = mz;
        return true;
    }
    bool changed = false;
    for (int i = 0; i < 9; i++)
        changed = changed || (i < 3 && c->hard[i] != hard[i]) || c->soft[i] != soft[i];
    /* a new stage and calibration (a first stage 1 of zero hard iron is the field as
     * given): heading and disturbance reference restart */
    if (c->stage != was && changed) {
        f->mag_n = 0;
        f->mag_ref_valid = false;
        f->mag_cand_norm = -1.0;
        f->mag_was_disturbed = false;
        f->hi_active = false;
        f->magcur_lp.ready = false;
    }
    gk_mag_online_apply(c, mx, my, mz, cal);
    return true;
}

/* dt: the step the gains are for; adv: the time the timers see (robust.py, class Notes). */
static void mag_step(GkRobust *f, GkQuaternion q6, double mx, double my, double mz, double gx, double gy,
                     double gz, double dt, double adv)
{
    const GkRobustSettings *p = &f->settings;
    /* A magnetometer slower than the IMU is read out again unchanged until its next
     * conversion (BROAD: 29 % of the rows): such a row was measured when it first came,
     * so it goes into E' with the orientation of then (robust.py _mag_step). */
    if (f->mag_row_valid && f->mag_row[0] == mx && f->mag_row[1] == my && f->mag_row[2] == mz) {
        q6 = f->mag_row_q6;
    } else {
        f->mag_row_valid = true;
        f->mag_row[0] = mx, f->mag_row[1] = my, f->mag_row[2] = mz;
        /* a new row was measured mag_delay before its gyro sample: the orientation of
         * then is q6 * exp(-omega mag_delay / 2), the rate of now held (not at a
         * duplicate time, adv = 0: its rate is not used); exp to first order,
         * (1, -omega mag_delay / 2) normalised with the product (robust.py: 0.7 % short
         * at 0.14 rad, BROAD's peak rate, and no sin, cos or sqrt per row) */
        if (p->mag_delay > 0.0 && adv > 0.0) {
            const double h = -0.5 * p->mag_delay;
            q6 = gk_quat_normalise(qmul(q6.w, q6.x, q6.y, q6.z, 1.0, h * gx, h * gy, h * gz));
        }
        f->mag_row_q6 = q6;
    }
    if (f->mag_online) { /* online hard/soft iron: robust.py _mag_online_step */
        double cal[3];
        if (!mag_online_step(f, mx, my, mz, gx, gy, gz, adv, cal))
            return;
        mx = cal[0], my = cal[1], mz = cal[2];
    }
    GkVector e = gk_quat_rotate(q6, (GkVector){mx, my, mz});
    const double norm = sqrt(e.x * e.x + e.y * e.y + e.z * e.z);
    if (norm < 1e-9)
        return;
    f->has_mag = true;

    const double dip = dip_angle(f, e.z, sqrt(e.x * e.x + e.y * e.y));
    const double x[2] = {norm, dip};
    /* Its step set here, not in update6: a deferred run finishes this sample after the
     * next one's update6 (gk_robust_update_deferred). */
    lowpass_set_step(&f->magcur_lp, dt);
    const double *cur = lowpass_step(&f->magcur_lp, x, 2);
    const double cn = cur[0], cd = cur[1];

    /* Disturbance detection against the learned reference. */
    bool undisturbed = false;
    if (f->mag_ref_valid)
        undisturbed = fabs(cn - f->mag_ref_norm) < p->mag_norm_th * f->mag_ref_norm
                      && fabs(cd - f->mag_ref_dip) < p->mag_dip_th;
    /* Hysteresis: after a disturbance the field must match for mag_min_match_time. */
    if (undisturbed) {
        f->mag_match_time += adv;
        undisturbed = f->mag_match_time >= p->mag_min_match_time || !f->mag_was_disturbed;
    } else {
        f->mag_match_time = 0.0;
    }
    if (undisturbed)
        f->mag_was_disturbed = false;
    else if (f->mag_ref_valid)
        f->mag_was_disturbed = true;
    if (undisturbed) {
        const double k = gain(&f->k_mag_ref, dt, p->mag_ref_tau);
        f->mag_ref_norm += k * (cn - f->mag_ref_norm);
        f->mag_ref_dip += k * (cd - f->mag_ref_dip);
        f->mag_reject_time = py_max(0.0, f->mag_reject_time - p->mag_rejection_factor * adv);
    } else {
        f->mag_reject_time += adv;
    }
    /* Candidate for a new reference: a self-consistent field held while moving. */
    if (!undisturbed) {
        if (f->mag_cand_norm > 0.0 && fabs(cn - f->mag_cand_norm) < p->mag_norm_th * f->mag_cand_norm
            && fabs(cd - f->mag_cand_dip) < p->mag_dip_th) {
            const double k = gain(&f->k_mag_ref, dt, p->mag_ref_tau);
            f->mag_cand_norm += k * (cn - f->mag_cand_norm);
            f->mag_cand_dip += k * (cd - f->mag_cand_dip);
            if (!f->mag_ref_valid || gx * gx + gy * gy + gz * gz >= f->mag_new_min_gyr2)
                f->mag_cand_time += adv;
            const double need = f->mag_ref_valid ? p->mag_new_time : p->mag_new_first_time;
            if (f->mag_cand_time >= need) {
                f->mag_ref_norm = f->mag_cand_norm;
                f->mag_ref_dip = f->mag_cand_dip;
                f->mag_ref_valid = true;
                f->mag_reject_time = 0.0;
                f->mag_cand_norm = -1.0;
                undisturbed = true;
            }
        } else {
            f->mag_cand_norm = cn, f->mag_cand_dip = cd, f->mag_cand_time = 0.0;
        }
    } else {
        f->mag_cand_norm = -1.0;
    }
    f->mag_undisturbed = undisturbed;

    /* Hard-iron compensation while disturbed. */
    bool compensated = false;
    if (undisturbed || !f->mag_ref_valid) {
        f->hi_active = false;
    } else {
        compensated = hard_iron_step(f, q6, mx, my, mz, &e, dt, adv);
        if (compensated)
            f->mag_reject_time = py_max(0.0, f->mag_reject_time - p->mag_rejection_factor * adv);
    }

    /* Heading correction: delta* = atan2(m_E,x, m_E,y) puts the field on North (+y). */
    /* a hard-iron-only online calibration: its heading error is that of a disturbed field */
    const bool rough = f->mag_online && f->mag_cal.stage == 1;
    if (f->mag_n == 0) {
        f->delta = gk_atan2(e.x, e.y);
        f->mag_n = 1;
        f->mag_k = 1.0, f->mag_k_disturbed = rough; /* covariance hooks */
        return;
    }
    double k;
    const bool trusted = undisturbed || compensated || !f->mag_ref_valid;
    if (trusted)
        k = gain(&f->k_tau_mag, dt, p->tau_mag);
    else if (f->mag_reject_time > p->mag_max_rejection_time)
        k = gain(&f->k_tau_mag, dt, p->tau_mag) / p->mag_rejection_factor;
    else
        return;
    /* Running mean at start-up: converges as 1/n until the low-pass gain takes over. */
    f->mag_n += 1;
    k = py_max(k, 1.0 / (double)f->mag_n);
    f->delta = wrap(f->delta + k * heading_error(f, e.x, e.y));
    f->mag_k = k, f->mag_k_disturbed = !trusted || rough; /* covariance hooks */
}

/* ---------------------------------------------------------------- the filter */

static void set_q9(GkRobust *f, GkQuaternion q6)
{
    if (f->q9_delta != f->delta) { /* delta is frozen while the field is disturbed */
        f->q9_delta = f->delta;
        /* delta lies in [-pi, pi], so u = delta / 4 is within the kernels' |u| <= pi/4:
         * sin and cos of 2u by the double-angle formulas, no argument reduction. */
        const double u = 0.25 * f->delta;
        const double su = gk_sin_kernel(u), cu = gk_cos_kernel(u);
        f->q9_sin = 2.0 * su * cu;
        f->q9_cos = (cu - su) * (cu + su);
    }
    const double dw = f->q9_cos, dz = f->q9_sin;
    f->q9 = qmul_vertical(dw, dz, q6);
}

/* Tilt from the first accelerometer sample, heading from the first field sample. */
static void initialise(GkRobust *f, double ax, double ay, double az, const double *mag, double adv)
{
    const double an = sqrt(ax * ax + ay * ay + az * az);
    if (an < 1e-9)
        return;
    const double a[3] = {ax, ay, az};
    lowpass_step(&f->acc_lp, a, 3);
    const double ex = ax / an, ey = ay / an, ez = az / an;
    const double cw = ez > -1.0 ? sqrt(0.5 * (1.0 + ez)) : 0.0;
    if (cw > 1e-6) {
        const double qw = cw, qx = 0.5 * ey / cw, qy = -0.5 * ex / cw;
        const double nrm = 1.0 / sqrt(qw * qw + qx * qx + qy * qy);
        f->qa = (GkQuaternion){qw * nrm, qx * nrm, qy * nrm, 0.0};
    } else
        f->qa = (GkQuaternion){0.0, 1.0, 0.0, 0.0};
    f->qg = GK_QUAT_IDENTITY;
    f->q6 = f->qa;
    const double w6 = f->q6.w, x6 = f->q6.x, y6 = f->q6.y, z6 = f->q6.z;
    const double r[14] = {1.0 - 2.0 * (y6 * y6 + z6 * z6), 2.0 * (x6 * y6 - w6 * z6),
                          2.0 * (x6 * z6 + w6 * y6),       2.0 * (x6 * y6 + w6 * z6),
                          1.0 - 2.0 * (x6 * x6 + z6 * z6), 2.0 * (y6 * z6 - w6 * x6),
                          0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    lowpass_step(&f->rb_lp, r, 14);
    f->initialised = true;
    f->mag_k = 0.0;
    f->mag_k_unknown = false;
    if (mag)
        mag_step(f, f->q6, mag[0], mag[1], mag[2], 0.0, 0.0, 0.0, f->dt_c, adv);
    set_q9(f, f->q6);
}

/* Heading updates the estimate's own heading counts for in the running mean after a gap. */
static long gap_prior_count(const GkRobust *f)
{
    const long n0 = (long)(GK_GAP_PRIOR_TIME / f->dt + 0.5);
    return n0 > 1 ? n0 : 1;
}

/* After a gap: the tilt's re-acquisition starts from the estimate's own gravity. */
static void gap_restart(GkRobust *f)
{
    const double *af = f->acc_lp.y;
    const double g = sqrt(af[0] * af[0] + af[1] * af[1] + af[2] * af[2]);
    const GkQuaternion qa = f->qa;
    const GkVector m = gk_quat_rotate((GkQuaternion){qa.w, -qa.x, -qa.y, -qa.z}, (GkVector){0.0, 0.0, g});
    f->gap_mean[0] = m.x, f->gap_mean[1] = m.y, f->gap_mean[2] = m.z;
    f->gap_n = gap_prior_count(f);
    f->gap_time = 0.0;
    f->gap_hold = (GK_GAP_RESTART_TAUS + GK_GAP_HOLD_TAUS) * f->settings.tau_acc;
}

/* One sample of the re-acquisition: the running mean of a_I, handed over to the
 * Butterworth (started in steady state at the mean) after GK_GAP_RESTART_TAUS tau_acc. */
static const double *gap_step(GkRobust *f, const double ai[3], double ds)
{
    double *m = f->gap_mean;
    f->gap_n += 1;
    const double k = 1.0 / (double)f->gap_n;
    m[0] += k * (ai[0] - m[0]);
    m[1] += k * (ai[1] - m[1]);
    m[2] += k * (ai[2] - m[2]);
    f->gap_time += ds;
    if (f->gap_time >= GK_GAP_RESTART_TAUS * f->settings.tau_acc) {
        f->gap_n = 0;
        f->acc_lp.ready = false;
        return lowpass_step(&f->acc_lp, m, 3);
    }
    return m;
}

/* A sample up to its 6D estimate f->q6. Returns whether the rest (finish: the
 * magnetometer step, with *mag, and q9) follows; *mag becomes NULL for a NaN field.
 * dt >= 0 (the caller refuses negative and NaN steps); the step the finish takes is
 * *dt_gain (the gains) with *advp (the timers), by the timing rules of the class Notes
 * in robust.py. */
static GK_ALWAYS_INLINE bool update6(GkRobust *f, const double gyr[3], const double acc[3],
                                     const double **magp, double dt, double *dt_gain, double *advp,
                                     bool *gapp)
{
    *gapp = false;
    const double *mag = *magp;
    const double gx = gyr[0], gy = gyr[1], gz = gyr[2];
    const double ax = acc[0], ay = acc[1], az = acc[2];
    /* A NaN anywhere in gyr/acc skips the sample: state kept. */
    if (isnan(gx) || isnan(gy) || isnan(gz) || isnan(ax) || isnan(ay) || isnan(az))
        return false;
    const GkRobustSettings *p = &f->settings;
    if (mag && (isnan(mag[0]) || isnan(mag[1]) || isnan(mag[2])))
        *magp = mag = NULL;

    /* Timing: ds the step taken, adv the time the timers see, dt grows the bias variance. */
    double ds = dt, adv = dt;
    bool predict = true;
    if (GK_UNLIKELY(dt > f->max_dt)) { /* a gap: one nominal period; rest and the window restart */
        ds = adv = f->dt;
        f->rest_time = 0.0;
        restart_bias_window(f);
        if (f->initialised)
            gap_restart(f);
        *gapp = true;
    } else if (GK_UNLIKELY(dt == 0.0)) { /* a duplicate time: the corrections alone */
        ds = f->dt;
        adv = 0.0;
        predict = false;
    }
    double dc = f->dt_c;
    if (GK_UNLIKELY(ds != dc) && fabs(ds - dc) > GK_DT_TOLERANCE * dc) {
        /* the first-order gains and the low-passes follow the step */
        f->dt_c = dc = ds;
        lowpass_set_step(&f->acc_lp, dc);
        lowpass_copy_step(&f->rb_lp, &f->acc_lp); /* the same tau_acc: the same coefficients */
        lowpass_set_step(&f->rest_lp, dc); /* magcur_lp: in mag_step */
    }
    *dt_gain = dc;
    *advp = adv;

    /* Rest detection and the bias measurement at rest. */
    const double ga[6] = {gx, gy, gz, ax, ay, az};
    const double *glp = lowpass_step(&f->rest_lp, ga, 6), *alp = glp + 3;
    const double dgx = gx - glp[0], dgy = gy - glp[1], dgz = gz - glp[2];
    const double dax = ax - alp[0], day = ay - alp[1], daz = az - alp[2];
    if (dgx * dgx + dgy * dgy + dgz * dgz < f->rest_th_gyr2
        && dax * dax + day * day + daz * daz < f->rest_th_acc2
        && glp[0] * glp[0] + glp[1] * glp[1] + glp[2] * glp[2] < f->rest_th_gyr_abs2)
        f->rest_time += adv;
    else
        f->rest_time = 0.0;
    f->at_rest = f->rest_time >= p->rest_min_time;

    if (!f->initialised) {
        initialise(f, ax, ay, az, mag, adv);
        return false;
    }

    /* Strapdown integration: q_g <- q_g * exp(omega dt / 2), omega = gyro - b - s gyro. */
    double *b = f->bias, *sc = f->scale;
    double w[3];
    if (GK_UNLIKELY(ds > GK_TRAPEZOID_PERIODS * f->dt) && f->has_g_prev) /* samples missing: */
        gk_robust_rate(f, 0.5 * (gx + f->g_prev[0]), 0.5 * (gy + f->g_prev[1]), /* the mean of */
                       0.5 * (gz + f->g_prev[2]), w); /* the previous and current rate */
    else
        gk_robust_rate(f, gx, gy, gz, w);
    const double wx = w[0], wy = w[1], wz = w[2];
    f->g_prev[0] = gx, f->g_prev[1] = gy, f->g_prev[2] = gz;
    f->has_g_prev = true;
    const double wn2 = wx * wx + wy * wy + wz * wz;
    GkQuaternion qg = f->qg;
    if (predict && wn2 > 1e-24) { /* |omega - b| > 1e-12 rad/s */
        double sinc, c;
        gk_sinc_cos_sq(0.25 * ds * ds * wn2, &sinc, &c); /* of half = |omega - b| dt / 2 */
        const double s = 0.5 * ds * sinc;                 /* sin(half) / |omega - b| */
        qg = gk_quat_renormalise(qmul(qg.w, qg.x, qg.y, qg.z, c, s * wx, s * wy, s * wz));
        f->qg = qg;
    }

    /* Accelerometer: low-pass in the almost-inertial frame, then tilt correction. */
    const GkVector ai = gk_quat_rotate(qg, (GkVector){ax, ay, az});
    const double aiv[3] = {ai.x, ai.y, ai.z};
    const double *af = GK_UNLIKELY(f->gap_n) ? gap_step(f, aiv, ds) : lowpass_step(&f->acc_lp, aiv, 3);
    GkQuaternion qa = f->qa;
    GkVector e = gk_quat_rotate(qa, (GkVector){af[0], af[1], af[2]});
    const double en = sqrt(e.x * e.x + e.y * e.y + e.z * e.z);
    double cx = 0.0, cy = 0.0;
    if (en > 1e-9) {
        /* Smallest rotation taking e onto the vertical (0, 0, 1): with u = e / |e|, the
         * reference's cos(half) = sqrt((1 + u_z) / 2) and sin(half) axis = (u_y, -u_x) / (2
         * cos(half)); multiplied through by |e| these are (|e| + e_z, e_y, -e_x) / D with
         * D = sqrt(2 |e| (|e| + e_z)): one square root and one division on the serial
         * chain instead of two and four. The result is unit to rounding. */
        const double ez1 = en + e.z; /* |e| (1 + u_z) >= 0 */
        const double inv = ez1 > 0.0 ? 1.0 / sqrt(2.0 * en * ez1) : 0.0;
        const double cw = ez1 * inv;
        double cxq, cyq;
        if (cw > 1e-6) {
            cxq = e.y * inv;
            cyq = -e.x * inv;
        } else { /* exactly upside down: any horizontal axis will do */
            cxq = 1.0;
            cyq = 0.0;
        }
        qa = gk_quat_renormalise(qmul_horizontal(cw, cxq, cyq, qa));
        f->qa = qa;
        /* Rotation vector of the correction, rad. */
        cx = 2.0 * cxq;
        cy = 2.0 * cyq;
    }
    /* Lag compensation, output only: the Butterworth's DC group delay is tau_acc, so in
     * steady drift q_a q_g lags by tau_acc times the correction rate c; its average over
     * tau_lead, times tau_acc, leads the output (not fed back into the filter state). */
    const GkQuaternion q6f = gk_quat_multiply(qa, qg);
    const bool hold = f->gap_hold > 0.0; /* after a gap: the re-acquisition is no drift */
    if (GK_UNLIKELY(hold)) {
        f->gap_hold -= ds;
    } else {
        const double kl = gain(&f->k_lead, dc, p->tau_lead);
        f->lead_x += kl * (cx / ds - f->lead_x);
        f->lead_y += kl * (cy / ds - f->lead_y);
    }
    const double lx = f->lead_x * p->tau_acc, ly = f->lead_y * p->tau_acc;
    const double ln2 = lx * lx + ly * ly;
    GkQuaternion q6 = q6f;
    if (ln2 > 1e-30) { /* lead angle |l| > 1e-15 rad */
        double sinc, c;
        gk_sinc_cos_sq(0.25 * ln2, &sinc, &c); /* of |l| / 2 */
        const double s = 0.5 * sinc;           /* sin(|l| / 2) / |l| */
        q6 = qmul_horizontal(c, s * lx, s * ly, q6f);
    }
    f->q6 = q6;

    /* Gyro bias Kalman filter, on the filter state (without the output lead). */
    const double w6 = q6f.w, x6 = q6f.x, y6 = q6f.y, z6 = q6f.z;
    const double r00 = 1.0 - 2.0 * (y6 * y6 + z6 * z6);
    const double r01 = 2.0 * (x6 * y6 - w6 * z6);
    const double r02 = 2.0 * (x6 * z6 + w6 * y6);
    const double r10 = 2.0 * (x6 * y6 + w6 * z6);
    const double r11 = 1.0 - 2.0 * (x6 * x6 + z6 * z6);
    const double r12 = 2.0 * (y6 * z6 - w6 * x6);
    /* the estimated gyro error b + s gyro, rad/s */
    const double e0 = b[0] + sc[0] * gx, e1 = b[1] + sc[1] * gy, e2 = b[2] + sc[2] * gz;
    const double rb0 = r00 * e0 + r01 * e1 + r02 * e2;
    const double rb1 = r10 * e0 + r11 * e1 + r12 * e2;
    const double rb[14] = {r00,      r01,      r02,      r10,      r11,      r12,      r00 * gx,
                           r01 * gy, r02 * gz, r10 * gx, r11 * gy, r12 * gz, rb0,      rb1};
    const double *lp = lowpass_step(&f->rb_lp, rb, 14);
    /* Random-walk prediction P += Q: the bias isotropic horizontally, scaled along the
     * vertical; the scale errors forget over the same time to gyro_scale_sigma^2. */
    double *P = f->err_cov;
    const double q = f->bias_sigma_init2 * dt / p->bias_forgetting_time;
    const double v0 = 2.0 * (x6 * z6 - w6 * y6);
    const double v1 = 2.0 * (y6 * z6 + w6 * x6);
    const double v2 = 1.0 - 2.0 * (x6 * x6 + y6 * y6);
    const double qv = q * (1.0 - p->bias_vertical_forgetting);
    P[0] += q - qv * v0 * v0;
    P[7] += q - qv * v1 * v1;
    P[14] += q - qv * v2 * v2;
    P[1] -= qv * v0 * v1;
    P[2] -= qv * v0 * v2;
    P[8] -= qv * v1 * v2;
    P[6] = P[1], P[12] = P[2], P[13] = P[8];
    const double qs = f->gyro_scale_sigma2 * dt / p->bias_forgetting_time;
    P[21] += qs;
    P[28] += qs;
    P[35] += qs;
    if (f->at_rest) {
        /* Observation: the low-passed gyro = b + noise. */
        kf_update3(f, glp[0], glp[1], glp[2], f->bias_sigma_rest2);
        restart_bias_window(f);
    } else if (GK_UNLIKELY(hold)) {
        restart_bias_window(f);
    } else {
        /* Window means of y = LP(R e) - c, of LP(R) and LP(R diag(gyro)), one update per
         * bias_window. */
        double *win = f->win;
        for (int i = 0; i < 12; i++)
            win[i] += lp[i] * adv;
        win[12] += lp[12] * adv - cx;
        win[13] += lp[13] * adv - cy;
        f->win_w2 += (gx * gx + gy * gy + gz * gz) * adv;
        f->win_t += adv;
        if (f->win_t >= p->bias_window) {
            const double it = 1.0 / f->win_t;
            const double r = f->bias_sigma_motion2 + f->bias_rate_noise2 * f->win_w2 * it;
            const double h0[6] = {win[0] * it, win[1] * it, win[2] * it, win[6] * it, win[7] * it, win[8] * it};
            const double h1[6] = {win[3] * it, win[4] * it, win[5] * it, win[9] * it, win[10] * it, win[11] * it};
            kf_update2(f, h0, h1, win[12] * it, win[13] * it, r);
            restart_bias_window(f);
        }
    }
    clip_bias(f);
    return true;
}

/* The rest of a sample whose 6D estimate was q6: heading correction about the vertical
 * from the field (if any), then q9. Reads and writes only the magnetometer's state and
 * q9, none of which update6 touches, and q6 only as given: so it may run after the next
 * sample's update6 with the same results (gk_robust_update_deferred). */
static GK_ALWAYS_INLINE void finish(GkRobust *f, GkQuaternion q6, const double *mag, const double gyr[3],
                                    double dt, double adv, bool gap)
{
    if (GK_UNLIKELY(gap) && f->mag_n > gap_prior_count(f))
        f->mag_n = gap_prior_count(f); /* the heading's running mean restarts */
    f->mag_k = 0.0;
    f->mag_k_unknown = false;
    if (mag)
        mag_step(f, q6, mag[0], mag[1], mag[2], gyr[0], gyr[1], gyr[2], dt, adv);
    set_q9(f, q6);
}

GK_CLONES_VEX
void gk_robust_update(GkRobust *f, const double gyr[3], const double acc[3], const double *mag,
                      double dt)
{
    double dg, adv;
    bool gap;
    if (update6(f, gyr, acc, &mag, dt, &dg, &adv, &gap))
        finish(f, f->q6, mag, gyr, dg, adv, gap);
}

/* Completes the deferred sample d: its orientation in *q, its 6D estimate in *q6. */
static GK_ALWAYS_INLINE void finish_deferred(GkRobust *f, GkRobustDeferred *d, GkQuaternion *q,
                                             GkQuaternion *q6)
{
    finish(f, d->q6, d->has_mag ? d->mag : NULL, d->gyr, d->dt, d->adv, d->gap);
    *q = f->has_mag ? f->q9 : d->q6;
    *q6 = d->q6;
    d->pending = false;
}

GK_CLONES_VEX
bool gk_robust_update_deferred(GkRobust *f, GkRobustDeferred *d, const double gyr[3], const double acc[3],
                               const double *mag, double dt, GkQuaternion *q, GkQuaternion *q6)
{
    double dg = 0.0, adv = 0.0;
    bool gap = false;
    const bool more = update6(f, gyr, acc, &mag, dt, &dg, &adv, &gap);
    const bool done = d->pending;
    if (done)
        finish_deferred(f, d, q, q6);
    d->pending = more;
    if (more) {
        d->q6 = f->q6;
        d->has_mag = mag != NULL;
        for (int k = 0; k < 3; k++) {
            d->gyr[k] = gyr[k];
            d->mag[k] = mag ? mag[k] : 0.0;
        }
        d->dt = dg;
        d->adv = adv;
        d->gap = gap;
    }
    return done;
}

void gk_robust_flush(GkRobust *f, GkRobustDeferred *d, GkQuaternion *q, GkQuaternion *q6)
{
    finish_deferred(f, d, q, q6);
}
