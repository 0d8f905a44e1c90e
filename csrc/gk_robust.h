/* The flagship filter: strapdown gyro integration, accelerometer tilt correction in an
 * almost-inertial frame, gyro bias estimation (at rest and in motion) and a heading-only
 * magnetometer correction with magnetic disturbance rejection.
 *
 * This is a port of the Python reference gimbalkit/filters/robust.py, where each step
 * is derived. It follows the reference statement by statement, except where an
 * algebraically equal form saves work on the serial chain of a sample (a short series
 * for sin/cos of small angles, a Newton renormalisation, the tilt correction with one
 * square root and one division, asin as atan2, merged low-pass channels); each such
 * place says so. Over all 20 BROAD trials the two agree to 1.4e-12 per quaternion
 * component (the bar is 1e-9; tests/ccore). */
#ifndef GK_ROBUST_H
#define GK_ROBUST_H

#include <stdbool.h>

#include "gk_mag_online.h"
#include "gk_quat.h"

/* Settings, in the order of the fields of RobustParams (units as documented there). */
typedef struct {
    double tau_acc;                  /* s */
    double tau_mag;                  /* s */
    double tau_lead;                 /* s */
    double bias_sigma_init;          /* rad/s */
    double bias_forgetting_time;     /* s */
    double bias_sigma_motion;        /* rad/s */
    double bias_window;              /* s */
    double bias_rate_noise;          /* 1 */
    double bias_vertical_forgetting; /* 1 */
    double bias_sigma_rest;          /* rad/s */
    double bias_clip;                /* rad/s */
    double gyro_scale_sigma;         /* 1 */
    double gyro_scale_clip;          /* 1 */
    double rest_tau;                 /* s */
    double rest_th_gyr;              /* rad/s */
    double rest_th_gyr_abs;          /* rad/s */
    double rest_th_acc;              /* m/s^2 */
    double rest_min_time;            /* s */
    double mag_current_tau;          /* s */
    double mag_ref_tau;              /* s */
    double mag_norm_th;              /* 1 (relative) */
    double mag_dip_th;               /* rad */
    double mag_min_match_time;       /* s */
    double mag_new_time;             /* s */
    double mag_new_first_time;       /* s */
    double mag_new_min_gyr;          /* rad/s */
    double mag_hard_iron_tau;        /* s */
    double mag_hard_iron_spread_tau; /* s */
    double mag_hard_iron_th;         /* 1 (relative to the reference norm) */
    double mag_hard_iron_min_time;   /* s */
    double mag_max_rejection_time;   /* s */
    double mag_rejection_factor;     /* 1 */
    double mag_delay;                /* s */
} GkRobustSettings;

#define GK_ROBUST_SETTINGS_COUNT 33

/* Fill settings from GK_ROBUST_SETTINGS_COUNT values in field order. */
void gk_robust_settings_from_array(GkRobustSettings *s, const double *v);

/* A first-order gain 1 - exp(-dt / tau), kept for the last dt it was computed for:
 * at a fixed rate every sample reuses it (the same value, without the exp call). */
typedef struct {
    double dt, value;
} GkGain;

/* 2nd-order Butterworth low-pass on up to 14 channels, on the state (output, its rate)
 * so that the step may vary: time constant tau, s; the step h, s, its coefficients are for. */
typedef struct {
    double tau, h, half, kv, cv;
    double y[14], v[14], u[14];
    bool ready;
} GkLowPass;

typedef struct {
    GkRobustSettings settings;
    double dt;        /* nominal step, s (1 / rate) */
    double max_dt;    /* longer steps are gaps, s */
    double dt_c;      /* step the first-order gains and the low-passes are derived for, s */
    double g_prev[3]; /* the previous sample's rate, rad/s (for a step over missing samples) */
    bool has_g_prev;
    /* squares of thresholds, computed once as the reference's `x ** 2` */
    double rest_th_gyr2, rest_th_acc2, rest_th_gyr_abs2, bias_sigma_init2, bias_sigma_rest2,
        bias_sigma_motion2, bias_rate_noise2, mag_new_min_gyr2, gyro_scale_sigma2;

    bool initialised;
    GkQuaternion qg;  /* strapdown orientation in the almost-inertial frame */
    GkQuaternion qa;  /* tilt correction, almost-inertial frame -> gravity-aligned */
    GkQuaternion q6;  /* gyro + accelerometer estimate (with the output lag compensation) */
    GkQuaternion q9;  /* with the heading correction */
    GkLowPass acc_lp; /* accelerometer in the almost-inertial frame */
    /* gap restart (robust.py, class Notes, Gap): running mean of a_I and its count (0: none),
     * its time, s, and the time the lead and the motion bias stay held, s */
    long gap_n;
    double gap_mean[3], gap_time, gap_hold;
    double lead_x, lead_y; /* averaged tilt-correction rate for the lag compensation, rad/s */
    double delta;     /* heading correction about the vertical, rad */
    long mag_n;       /* heading updates so far */
    double bias[3];   /* gyro bias, sensor frame, rad/s */
    double scale[3];  /* gyro scale-factor error, 1: the gyro reads (1 + s) omega + b */
    double err_cov[36]; /* covariance of (bias, scale), row-major 6x6 */
    /* first two rows of R(q6), of R(q6) diag(gyro) and of R(q6) (b + s gyro) */
    GkLowPass rb_lp;
    double win[14];
    double win_t, win_w2;
    GkLowPass rest_lp; /* gyro and accelerometer (channels 0-2, 3-5) for rest detection */
    double rest_time;
    bool at_rest;
    GkLowPass magcur_lp; /* field norm and dip */
    double mag_ref_norm, mag_ref_dip;
    bool mag_ref_valid;
    double mag_cand_norm, mag_cand_dip, mag_cand_time;
    bool mag_undisturbed;
    double mag_reject_time, mag_match_time;
    bool mag_was_disturbed;
    bool hi_active;   /* a sensor-fixed field offset is being tracked */
    double hi[3];     /* that offset, uT, sensor frame */
    double hi_var;    /* mean square spread of its measurements, uT^2 */
    double hi_time;   /* time tracked, s */
    /* the last new field row (mag_row_valid: one was seen) and the 6D estimate when it
     * came: a repeated row goes into E' with that orientation (robust.py _mag_step) */
    bool mag_row_valid;
    double mag_row[3];
    GkQuaternion mag_row_q6;
    bool has_mag;
    /* covariance hooks (gk_covariance.c reads them): the heading gain of the last
     * sample, 0 when none, and whether its field was still disturbed */
    double mag_k;
    bool mag_k_disturbed;
    bool mag_k_unknown; /* the online calibration has not converged: heading unknown */
    /* caches of values that change rarely (same values as computing them anew) */
    GkGain k_mag_ref, k_tau_mag, k_hard_iron, k_hard_iron_spread, k_lead;
    double q9_delta, q9_cos, q9_sin; /* cos, sin of delta / 2 for that delta */
    double dip_anchor, dip_anchor_cos, dip_anchor_sin; /* rad; see dip_angle */
    bool mag_online;       /* estimate hard/soft iron online (gk_mag_online.h) */
    GkMagOnline mag_cal;   /* its state */
} GkRobust;

/* The gyro rate with the estimated errors taken out, rad/s: omega = g - b - s g (the gyro
 * reads (1 + s) omega + b to first order; robust.py RobustFilter._rate). */
static inline void gk_robust_rate(const GkRobust *f, double gx, double gy, double gz, double w[3])
{
    const double *b = f->bias, *sc = f->scale;
    w[0] = gx - b[0] - sc[0] * gx;
    w[1] = gy - b[1] - sc[1] * gy;
    w[2] = gz - b[2] - sc[2] * gz;
}

/* dt: the nominal step 1/rate, s; max_dt: longer steps are gaps, s (robust.py, class Notes). */
void gk_robust_init(GkRobust *f, const GkRobustSettings *settings, double dt, double max_dt);
void gk_robust_reset(GkRobust *f);
/* One sample: gyr rad/s, acc m/s^2, mag uT or NULL (6D), dt s >= 0 and not NaN (the
 * caller refuses others): 0 is a duplicate time, beyond max_dt a gap (robust.py, class
 * Notes). A sample with NaN in gyr or acc is skipped; a NaN field is treated as absent. */
void gk_robust_update(GkRobust *f, const double gyr[3], const double acc[3], const double *mag,
                      double dt);
/* A sample whose magnetometer step (and q9) is deferred until after the next sample's
 * 6D part, for whole-array runs. The two share no state, so the core overlaps their
 * serial chains: 6-9 % more samples per second over a BROAD trial, 9D, on Zen 4. Every
 * state update and result is the same, bit for bit, as by gk_robust_update.
 * d holds the deferred sample: zero it before the first call. Returns whether the
 * previous sample is now complete, its orientation then in *q and its 6D estimate in
 * *q6. If d->pending after the call, the current sample is not complete yet (call
 * gk_robust_flush after the last one); otherwise it is, and gk_robust_quaternion and
 * f->q6 give it. */
typedef struct {
    bool pending;
    bool has_mag;
    GkQuaternion q6;
    double gyr[3], mag[3], dt, adv; /* dt: the step of its gains, adv: of its timers */
    bool gap; /* it followed a gap (its heading's running mean restarts) */
} GkRobustDeferred;
bool gk_robust_update_deferred(GkRobust *f, GkRobustDeferred *d, const double gyr[3], const double acc[3],
                               const double *mag, double dt, GkQuaternion *q, GkQuaternion *q6);
/* Completes the deferred sample (d->pending): its orientation in *q, 6D estimate in *q6. */
void gk_robust_flush(GkRobust *f, GkRobustDeferred *d, GkQuaternion *q, GkQuaternion *q6);
/* Switch the online magnetometer calibration on or off (off after gk_robust_init), with
 * an optional seed (seed_hard NULL: none; see gk_mag_online_init), and reset the filter. */
void gk_robust_mag_online(GkRobust *f, bool enabled, const double *seed_hard, const double *seed_soft,
                          double seed_field, double seed_residual);
/* 9D estimate once a field sample was used, else the 6D one. */
GkQuaternion gk_robust_quaternion(const GkRobust *f);
/* True while the field departs from the learned reference (false until one exists). */
bool gk_robust_mag_disturbed(const GkRobust *f);

#endif /* GK_ROBUST_H */
