#include "gk_mag_online.h"

#include <math.h>
#include <string.h>

#define GK_PI 3.141592653589793
/* _mag_online.py SAMPLE_TURN (5 degrees), MAX_INTERVAL, MIN_INTERVAL, FIT_INTERVAL,
 * CONVERGED_SIGMA, _MIN_INTERVALS, _MIN_REGIONS. */
#define SAMPLE_TURN (5.0 * (GK_PI / 180.0)) /* as math.radians */
#define MAX_INTERVAL 1.0
#define MIN_INTERVAL 0.02
#define FIT_INTERVAL 1.0
#define CONVERGED_SIGMA 0.05
#define MIN_INTERVALS 20
#define MIN_REGIONS 10
#define MIN_HARD_INTERVALS 4
#define MIN_HARD_REGIONS 4
#define N GK_MAG_UNKNOWNS
/* gimbalkit.calibration.quality: MAG_MAX_RESIDUAL_PCT, MAG_FIELD_RANGE_UT,
 * MAG_MAX_HARD_IRON_UT. */
#define MAX_RESIDUAL_PCT 4.5
#define FIELD_MIN_UT 22.0
#define FIELD_MAX_UT 67.0
#define MAX_HARD_IRON_UT 180.0
/* _mag_online.py FULL_MIN_COVERAGE: gimbalkit.calibration.magnetometer.MIN_COVERAGE. */
#define FULL_MIN_COVERAGE 0.3
/* _mag_online.py HARD_ZERO_SIGMAS */
#define HARD_ZERO_SIGMAS 3.0
/* _mag_online.py SOFT_IDENTITY_SIGMAS */
#define SOFT_IDENTITY_SIGMAS 3.0
/* _mag_online.py HARD_SIGMA */
#define HARD_SIGMA 0.40
/* gimbalkit.calibration.coverage: the equal-area layout (MotionCal's quality.c). */
#define CAP_LAT (78.52 * (GK_PI / 180.0))
#define MID_LAT (42.84 * (GK_PI / 180.0))
#define N_MID 15
#define N_LOW 34

static void restart(GkMagOnline *c, double mx, double my, double mz)
{
    c->start[0] = mx, c->start[1] = my, c->start[2] = mz;
    memset(c->G, 0, sizeof c->G);
    memset(c->om, 0, sizeof c->om);
    c->turn = 0.0;
    c->t_int = 0.0;
}

void gk_mag_online_init(GkMagOnline *c, const double *seed_hard, const double *seed_soft, double seed_field,
                        double seed_residual)
{
    memset(c, 0, sizeof(*c));
    if (seed_hard && seed_soft) {
        c->has_seed = true;
        memcpy(c->seed_hard, seed_hard, sizeof c->seed_hard);
        memcpy(c->seed_soft, seed_soft, sizeof c->seed_soft);
        c->seed_field = seed_field;
        c->seed_residual = seed_residual;
    }
    gk_mag_online_reset(c);
}

void gk_mag_online_reset(GkMagOnline *c)
{
    memset(c->H, 0, sizeof c->H);
    memset(c->g, 0, sizeof c->g);
    c->r0 = 0.0;
    memset(c->Hh, 0, sizeof c->Hh);
    memset(c->gh, 0, sizeof c->gh);
    c->r0h = 0.0;
    c->intervals = 0;
    c->has_prev = false;
    memset(c->prev, 0, sizeof c->prev);
    restart(c, 0.0, 0.0, 0.0);
    c->t_fit = 0.0;
    memset(c->points, 0, sizeof c->points);
    memset(c->filled, 0, sizeof c->filled);
    c->n_filled = 0;
    memset(c->sum, 0, sizeof c->sum);
    c->count = 0;
    c->fits = 0;
    c->sigma_hard_uT = INFINITY;
    if (c->has_seed) {
        memcpy(c->hard, c->seed_hard, sizeof c->hard);
        memcpy(c->soft, c->seed_soft, sizeof c->soft);
        c->field_uT = c->seed_field;
        c->residual_pct = c->seed_residual;
        c->converged = true;
        c->stage = 2;
    } else {
        static const double eye[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
        memset(c->hard, 0, sizeof c->hard);
        memcpy(c->soft, eye, sizeof c->soft);
        c->field_uT = 0.0;
        c->residual_pct = 0.0;
        c->converged = false;
        c->stage = 0;
    }
}

/* _mag_online.py _calibrated: soft (m - b), the one calibration of a field sample. */
static void calibrated(double mx, double my, double mz, double bx, double by, double bz, const double *s,
                       double out[3])
{
    const double x = mx - bx, y = my - by, z = mz - bz;
    out[0] = s[0] * x + s[1] * y + s[2] * z;
    out[1] = s[3] * x + s[4] * y + s[5] * z;
    out[2] = s[6] * x + s[7] * y + s[8] * z;
}

void gk_mag_online_apply(const GkMagOnline *c, double mx, double my, double mz, double out[3])
{
    calibrated(mx, my, mz, c->hard[0], c->hard[1], c->hard[2], c->soft, out);
}

/* gimbalkit.calibration.coverage.region_index for one direction. */
static int region_of(double x, double y, double z)
{
    const double n = sqrt(x * x + y * y + z * z);
    double s = z / n;
    s = s < -1.0 ? -1.0 : (s > 1.0 ? 1.0 : s);
    const double lat = asin(s);
    double lon = fmod(atan2(y / n, x / n), 2.0 * GK_PI);
    if (lon < 0.0)
        lon += 2.0 * GK_PI;
    if (lon >= 2.0 * GK_PI) /* numpy.mod's result is below the modulus */
        lon = 0.0;
    const double a = fabs(lat);
    int idx;
    if (a > CAP_LAT) {
        idx = 0;
    } else if (a > MID_LAT) {
        int k = (int)(lon / (2.0 * GK_PI) * N_MID);
        idx = 1 + (k < N_MID - 1 ? k : N_MID - 1);
    } else {
        int k = (int)(lon / (2.0 * GK_PI) * N_LOW);
        idx = 1 + N_MID + (k < N_LOW - 1 ? k : N_LOW - 1);
    }
    return lat >= 0.0 ? idx : idx + GK_MAG_REGIONS / 2;
}

static int region(const GkMagOnline *c, double mx, double my, double mz)
{
    double v[3];
    if (c->converged) { /* calibrated (also at stage 1); before, relative to the mean */
        gk_mag_online_apply(c, mx, my, mz, v);
    } else {
        const double k = 1.0 / (double)c->count;
        v[0] = mx - c->sum[0] * k, v[1] = my - c->sum[1] * k, v[2] = mz - c->sum[2] * k;
    }
    if (v[0] * v[0] + v[1] * v[1] + v[2] * v[2] <= 1e-18)
        return -1;
    return region_of(v[0], v[1], v[2]);
}

static void take(GkMagOnline *c, double mx, double my, double mz)
{
    c->sum[0] += mx;
    c->sum[1] += my;
    c->sum[2] += mz;
    c->count += 1;
    const int k = region(c, mx, my, mz);
    if (k >= 0) {
        if (!c->filled[k]) {
            c->filled[k] = true;
            c->n_filled += 1;
        }
        c->points[k][0] = mx, c->points[k][1] = my, c->points[k][2] = mz;
    }
}

static void accumulate(GkMagOnline *c, double mx, double my, double mz)
{
    const double *s = c->start, *G = c->G, *o = c->om;
    const double dx = mx - s[0], dy = my - s[1], dz = mz - s[2];
    const double rows[3][9] = {
        {dx + G[0], G[1], G[2], dy + G[3], dz + G[4], G[5], 0.0, o[2], -o[1]},
        {G[6], dy + G[7], G[8], dx + G[9], G[10], dz + G[11], -o[2], 0.0, o[0]},
        {G[12], G[13], dz + G[14], G[15], dx + G[16], dy + G[17], o[1], -o[0], 0.0},
    };
    for (int q = 0; q < 3; q++) {
        const double *a = rows[q];
        /* hard iron only, W = I: (a0 + a1 + a2) + (a6, a7, a8) . b = 0 */
        const double yh = -(a[0] + a[1] + a[2]);
        for (int i = 0; i < 3; i++) {
            c->gh[i] += a[6 + i] * yh;
            for (int j = 0; j < 3; j++)
                c->Hh[i * 3 + j] += a[6 + i] * a[6 + j];
        }
        c->r0h += yh * yh;
        const double r[N] = {a[0] - a[2], a[1] - a[2], a[3], a[4], a[5], a[6], a[7], a[8]};
        const double y = -3.0 * a[2];
        for (int i = 0; i < N; i++) {
            const double ri = r[i];
            c->g[i] += ri * y;
            for (int j = 0; j < N; j++)
                c->H[i * N + j] += ri * r[j];
        }
        c->r0 += y * y;
    }
    c->intervals += 1;
}

static bool cholesky(const double *a, double *L, int n)
{
    memset(L, 0, sizeof(double) * n * n);
    for (int i = 0; i < n; i++) {
        for (int j = 0; j <= i; j++) {
            double s = a[i * n + j];
            for (int k = 0; k < j; k++)
                s -= L[i * n + k] * L[j * n + k];
            if (i == j) {
                if (!(s > 0.0))
                    return false;
                L[i * n + i] = sqrt(s);
            } else {
                L[i * n + j] = s / L[j * n + j];
            }
        }
    }
    return true;
}

static void cholesky_solve(const double *L, const double *b, double *x, int n)
{
    double y[N];
    for (int i = 0; i < n; i++) {
        double s = b[i];
        for (int k = 0; k < i; k++)
            s -= L[i * n + k] * y[k];
        y[i] = s / L[i * n + i];
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = y[i];
        for (int k = i + 1; k < n; k++)
            s -= L[k * n + i] * x[k];
        x[i] = s / L[i * n + i];
    }
}

static void rebin(GkMagOnline *c)
{
    double pts[GK_MAG_REGIONS][3];
    int n = 0;
    for (int k = 0; k < GK_MAG_REGIONS; k++)
        if (c->filled[k]) {
            memcpy(pts[n], c->points[k], sizeof pts[n]);
            n++;
        }
    memset(c->filled, 0, sizeof c->filled);
    c->n_filled = 0;
    for (int i = 0; i < n; i++) {
        const int k = region(c, pts[i][0], pts[i][1], pts[i][2]);
        if (k >= 0) {
            if (!c->filled[k]) {
                c->filled[k] = true;
                c->n_filled += 1;
            }
            memcpy(c->points[k], pts[i], sizeof pts[i]);
        }
    }
}

static double py_max(double a, double b) /* Python max(a, b) */
{
    return b > a ? b : a;
}

/* Field strength (mean calibrated norm of the buffer), uT, and the norms' spread, %. */
static void buffer_norms(const GkMagOnline *c, double bx, double by, double bz, const double *soft,
                         double *field_out, double *residual_out)
{
    double total = 0.0, total2 = 0.0;
    int n = 0;
    for (int j = 0; j < GK_MAG_REGIONS; j++) {
        if (c->filled[j]) {
            double v[3];
            calibrated(c->points[j][0], c->points[j][1], c->points[j][2], bx, by, bz, soft, v);
            const double vx = v[0], vy = v[1], vz = v[2];
            const double r = sqrt(vx * vx + vy * vy + vz * vz);
            total += r;
            total2 += r * r;
            n += 1;
        }
    }
    const double field = total / n;
    *field_out = field;
    *residual_out = field > 0.0 ? 100.0 * sqrt(py_max(total2 / n - field * field, 0.0)) / field : INFINITY;
}

/* _mag_online.py _covered: regions the buffer fills calibrated with a candidate. */
static int covered(const GkMagOnline *c, double bx, double by, double bz, const double *soft)
{
    bool seen[GK_MAG_REGIONS] = {false};
    int n = 0;
    for (int j = 0; j < GK_MAG_REGIONS; j++) {
        if (c->filled[j]) {
            double v[3];
            calibrated(c->points[j][0], c->points[j][1], c->points[j][2], bx, by, bz, soft, v);
            const double vx = v[0], vy = v[1], vz = v[2];
            if (vx * vx + vy * vy + vz * vz <= 1e-18)
                continue;
            const int k = region_of(vx, vy, vz);
            if (!seen[k]) {
                seen[k] = true;
                n += 1;
            }
        }
    }
    return n;
}

/* _mag_online.py _adopt: a solution that passed its stage's tests becomes the calibration. */
static void adopt(GkMagOnline *c, double bx, double by, double bz, const double soft[9], double field,
                  double residual, double sigma, int stage)
{
    c->hard[0] = bx, c->hard[1] = by, c->hard[2] = bz;
    memcpy(c->soft, soft, 9 * sizeof(double));
    c->field_uT = field;
    c->residual_pct = residual;
    c->sigma_hard_uT = sigma;
    c->converged = true;
    c->stage = stage;
    c->fits += 1;
}

/* _mag_online.py _solve_hard: the hard-iron-only fit (soft iron the identity). */
static bool solve_hard(GkMagOnline *c)
{
    double L[9], x[3];
    if (!cholesky(c->Hh, L, 3))
        return false;
    cholesky_solve(L, c->gh, x, 3);
    double rss = c->r0h;
    for (int i = 0; i < 3; i++) {
        rss -= 2.0 * c->gh[i] * x[i];
        for (int j = 0; j < 3; j++)
            rss += x[i] * c->Hh[i * 3 + j] * x[j];
    }
    const double s2 = py_max(rss, 0.0) / (double)(3 * c->intervals - 3);
    double var = 0.0;
    for (int i = 0; i < 3; i++) {
        double e[3] = {0}, v[3];
        e[i] = 1.0;
        cholesky_solve(L, e, v, 3);
        var = py_max(var, v[i] * s2);
    }
    double bx = x[0], by = x[1], bz = x[2];
    const double sigma = sqrt(var);
    static const double eye[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    double field, residual;
    buffer_norms(c, bx, by, bz, eye, &field, &residual);
    if (bx * bx + by * by + bz * bz <= pow(HARD_ZERO_SIGMAS * sigma, 2.0)) {
        /* no evidence of a hard iron: wait for a confident fit, then the field as given */
        if (sigma > CONVERGED_SIGMA * field)
            return false;
        bx = by = bz = 0.0;
        buffer_norms(c, bx, by, bz, eye, &field, &residual);
    }
    if (!(sigma <= HARD_SIGMA * field && FIELD_MIN_UT <= field && field <= FIELD_MAX_UT
          && bx * bx + by * by + bz * bz <= pow(MAX_HARD_IRON_UT, 2.0)))
        return false;
    adopt(c, bx, by, bz, eye, field, residual, sigma, 1);
    return true;
}

/* _mag_online.py _solve_full. */
static bool solve_full(GkMagOnline *c)
{
    double L[N * N], x[N];
    if (!cholesky(c->H, L, N))
        return false;
    cholesky_solve(L, c->g, x, N);
    double rss = c->r0;
    for (int i = 0; i < N; i++) {
        rss -= 2.0 * c->g[i] * x[i];
        for (int j = 0; j < N; j++)
            rss += x[i] * c->H[i * N + j] * x[j];
    }
    const double s2 = py_max(rss, 0.0) / (double)(3 * c->intervals - N);
    double var[N];
    for (int i = 0; i < N; i++) {
        double e[N] = {0}, v[N];
        e[i] = 1.0;
        cholesky_solve(L, e, v, N);
        var[i] = v[i] * s2;
    }
    const double w11 = x[0], w22 = x[1], w12 = x[2], w13 = x[3], w23 = x[4];
    const double c1 = x[5], c2 = x[6], c3 = x[7];
    const double w33 = 3.0 - w11 - w22;
    const double m2 = w11 * w22 - w12 * w12;
    const double det = w11 * (w22 * w33 - w23 * w23) - w12 * (w12 * w33 - w23 * w13)
                       + w13 * (w12 * w23 - w22 * w13);
    if (!(w11 > 0.0 && m2 > 0.0 && det > 0.0))
        return false;
    const double i00 = (w22 * w33 - w23 * w23) / det;
    const double i01 = (w13 * w23 - w12 * w33) / det;
    const double i02 = (w12 * w23 - w13 * w22) / det;
    const double i11 = (w11 * w33 - w13 * w13) / det;
    const double i12 = (w12 * w13 - w11 * w23) / det;
    const double i22 = m2 / det;
    const double bx = i00 * c1 + i01 * c2 + i02 * c3;
    const double by = i01 * c1 + i11 * c2 + i12 * c3;
    const double bz = i02 * c1 + i12 * c2 + i22 * c3;
    const double k = pow(det, -1.0 / 3.0);
    const double soft[9] = {k * w11, k * w12, k * w13, k * w12, k * w22, k * w23, k * w13, k * w23, k * w33};
    double field, residual;
    buffer_norms(c, bx, by, bz, soft, &field, &residual);
    if (covered(c, bx, by, bz, soft) < FULL_MIN_COVERAGE * GK_MAG_REGIONS)
        return false;
    const double sigma_c = k * sqrt(py_max(py_max(py_max(var[5], var[6]), var[7]), 0.0));
    const double sigma_w
        = k * sqrt(py_max(py_max(py_max(py_max(py_max(var[0], var[1]), var[2]), var[3]), var[4]), 0.0));
    if (!(sigma_c <= CONVERGED_SIGMA * field && sigma_w <= CONVERGED_SIGMA && residual <= MAX_RESIDUAL_PCT
          && FIELD_MIN_UT <= field && field <= FIELD_MAX_UT
          && bx * bx + by * by + bz * bz <= pow(MAX_HARD_IRON_UT, 2.0)))
        return false;
    const bool first = c->stage < 2;
    if (first) { /* significantly not the identity? (x: w11, w22, w12, w13, w23 first) */
        bool seen = false;
        for (int i = 0; i < 5; i++) {
            const double d = x[i] - (i < 2 ? 1.0 : 0.0);
            if (d * d > SOFT_IDENTITY_SIGMAS * SOFT_IDENTITY_SIGMAS * var[i])
                seen = true;
        }
        if (!seen)
            return false;
    }
    adopt(c, bx, by, bz, soft, field, residual, sigma_c, 2);
    if (first)
        rebin(c);
    return true;
}

/* _mag_online.py _solve: the full fit once the buffer covers enough, else (never at
 * stage 2) the hard-iron-only one. */
static bool solve(GkMagOnline *c)
{
    if (c->intervals >= MIN_INTERVALS && c->n_filled >= py_max(MIN_REGIONS, FULL_MIN_COVERAGE * GK_MAG_REGIONS)
        && solve_full(c))
        return true;
    if (c->stage < 2 && c->intervals >= MIN_HARD_INTERVALS && c->n_filled >= MIN_HARD_REGIONS)
        return solve_hard(c);
    return false;
}

bool gk_mag_online_step(GkMagOnline *c, double mx, double my, double mz, double wx, double wy, double wz,
                        double adv, bool disturbed)
{
    if (disturbed && c->converged) {
        c->has_prev = true;
        const double p[6] = {mx, my, mz, wx, wy, wz};
        memcpy(c->prev, p, sizeof p);
        restart(c, mx, my, mz);
    } else if (!c->has_prev) {
        c->has_prev = true;
        const double p[6] = {mx, my, mz, wx, wy, wz};
        memcpy(c->prev, p, sizeof p);
        c->start[0] = mx, c->start[1] = my, c->start[2] = mz;
        take(c, mx, my, mz);
    } else {
        const double *p = c->prev;
        const double ax = 0.5 * (mx + p[0]), ay = 0.5 * (my + p[1]), az = 0.5 * (mz + p[2]);
        const double ox = 0.5 * (wx + p[3]) * adv, oy = 0.5 * (wy + p[4]) * adv, oz = 0.5 * (wz + p[5]) * adv;
        const double q[6] = {mx, my, mz, wx, wy, wz};
        memcpy(c->prev, q, sizeof q);
        double *G = c->G;
        G[1] += -oz * ay;
        G[2] += oy * az;
        G[3] += -oz * ax;
        G[4] += oy * ax;
        G[5] += -oz * az + oy * ay;
        G[6] += oz * ax;
        G[8] += -ox * az;
        G[9] += oz * ay;
        G[10] += -ox * ax + oz * az;
        G[11] += -ox * ay;
        G[12] += -oy * ax;
        G[13] += ox * ay;
        G[15] += -oy * ay + ox * ax;
        G[16] += -oy * az;
        G[17] += ox * az;
        c->om[0] += ox;
        c->om[1] += oy;
        c->om[2] += oz;
        c->turn += sqrt(ox * ox + oy * oy + oz * oz);
        c->t_int += adv;
        if (c->turn >= SAMPLE_TURN) {
            if (MIN_INTERVAL <= c->t_int && c->t_int <= MAX_INTERVAL) {
                accumulate(c, mx, my, mz);
                take(c, mx, my, mz);
            }
            restart(c, mx, my, mz);
        } else if (c->t_int > MAX_INTERVAL) {
            restart(c, mx, my, mz);
        }
    }
    c->t_fit += adv;
    if (c->t_fit >= FIT_INTERVAL) {
        c->t_fit = 0.0;
        return solve(c);
    }
    return false;
}
