/* Covariance of the flagship's orientation error: the error model of its corrections.
 *
 * A port of the Python reference gimbalkit/filters/_covariance.py, where the model is
 * derived; it follows the reference statement by statement. The error is the earth-frame
 * rotation vector d with q_true = exp(d / 2) * q_est; P = E[d d^T], rad^2, row-major. */
#ifndef GK_COVARIANCE_H
#define GK_COVARIANCE_H

#include <stdbool.h>

#include "gk_robust.h"

/* Settings, in the order of the fields of CovarianceParams (units as documented there). */
typedef struct {
    double gyro_noise;           /* rad/s/sqrt(Hz) */
    double rate_noise;           /* sqrt(s) */
    double acc_noise;            /* m/s^2 */
    double acc_correlation_time; /* s */
    double mag_heading_sigma;    /* rad */
    double mag_correlation_time; /* s */
    double mag_disturbed_factor; /* 1 */
    double tilt_sigma_init;      /* rad */
    double bias_scale;           /* 1 */
    double tilt_bias_time;       /* s */
    double tilt_sigma_floor;     /* rad */
    double heading_sigma_floor;  /* rad */
    double lead_uncertainty;     /* 1 */
    double mag_rate_sigma;       /* s */
} GkCovarianceSettings;

#define GK_COVARIANCE_SETTINGS_COUNT 14

/* Largest heading variance, rad^2: a heading uniform on the circle (pi^2 / 3). */
#define GK_HEADING_VARIANCE_CAP 3.289868133696453

typedef struct {
    GkCovarianceSettings settings;
    double tau_acc, tau_mag; /* the filter's time constants, s */
    double P[9];             /* rad^2, row-major, earth frame */
    double t_z;              /* time since the magnetometer last corrected the heading, s */
    double lead2;            /* square of the output's lag-compensation angle, rad^2 */
    double ds, ka;           /* the tilt gain 1 - exp(-ds / tau_acc) for step ds */
} GkCovariance;

/* Fill settings from GK_COVARIANCE_SETTINGS_COUNT values in field order. */
void gk_covariance_settings_from_array(GkCovarianceSettings *s, const double *v);
void gk_covariance_init(GkCovariance *c, const GkCovarianceSettings *s, double tau_acc, double tau_mag);
/* The reported covariance: P plus the persistent floors (rad^2, row-major). */
void gk_covariance_output(const GkCovariance *c, double out[9]);
/* Back to the prior: tilt tilt_sigma_init^2 per axis, heading unknown. */
void gk_covariance_reset(GkCovariance *c);
/* After gk_robust_update(f, gyr, acc, mag, dt): propagate over that sample. started:
 * whether f was initialised before the sample. */
void gk_covariance_track(GkCovariance *c, const GkRobust *f, const double gyr[3], const double acc[3], double dt,
                         bool started);

#endif /* GK_COVARIANCE_H */
