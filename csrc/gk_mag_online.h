/* Online magnetometer hard- and soft-iron calibration for the flagship filter: a port of
 * the Python reference gimbalkit/filters/_mag_online.py, statement by statement, where
 * the method is derived (the kinematic fit W dm + w x (W m) - w x c = 0 over intervals of
 * SAMPLE_TURN of turn, normal equations solved by Cholesky, a 100-region binned buffer of
 * gimbalkit.calibration.coverage's layout for the coverage and the plausibility test). */
#ifndef GK_MAG_ONLINE_H
#define GK_MAG_ONLINE_H

#include <stdbool.h>

#define GK_MAG_REGIONS 100
#define GK_MAG_UNKNOWNS 8

typedef struct {
    /* the seed (a saved calibration), used by every reset */
    bool has_seed;
    double seed_hard[3], seed_soft[9], seed_field, seed_residual;
    /* normal equations H x = g of the kinematic fit, and sum y^2 */
    double H[GK_MAG_UNKNOWNS * GK_MAG_UNKNOWNS], g[GK_MAG_UNKNOWNS], r0;
    /* ... and of the hard-iron-only fit (W = I, 3 unknowns) */
    double Hh[9], gh[3], r0h;
    long intervals;
    /* the open interval */
    bool has_prev;
    double prev[6];  /* previous field (uT) and rate (rad/s) */
    double start[3]; /* field at the interval's start, uT */
    double G[18];    /* sum dt [w]x M(m), 3x6 row-major */
    double om[3];    /* sum dt w, rad */
    double turn, t_int, t_fit;
    /* binned buffer */
    double points[GK_MAG_REGIONS][3];
    bool filled[GK_MAG_REGIONS];
    int n_filled;
    double sum[3];
    long count;
    /* the estimate: m_cal = soft (m - hard) */
    double hard[3], soft[9], field_uT, residual_pct, sigma_hard_uT;
    bool converged;
    int stage; /* 0 none, 1 hard iron only, 2 hard and soft iron (or a seed) */
    long fits;
} GkMagOnline;

/* Set up with an optional seed (hard uT, soft 3x3 row-major, field uT, residual %; NULL
 * hard: no seed) and reset. */
void gk_mag_online_init(GkMagOnline *c, const double *seed_hard, const double *seed_soft, double seed_field,
                        double seed_residual);
/* Forget the fit, the buffer and the estimate (back to the seed, or to none). */
void gk_mag_online_reset(GkMagOnline *c);
/* One raw sample: field uT, rate rad/s (as measured), adv s, disturbed: the filter sees a
 * magnetic disturbance. Returns whether the estimate changed. */
bool gk_mag_online_step(GkMagOnline *c, double mx, double my, double mz, double wx, double wy, double wz,
                        double adv, bool disturbed);
/* The field corrected with the current estimate, uT. */
void gk_mag_online_apply(const GkMagOnline *c, double mx, double my, double mz, double out[3]);

#endif /* GK_MAG_ONLINE_H */
