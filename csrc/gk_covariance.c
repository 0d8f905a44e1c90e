/* Port of gimbalkit/filters/_covariance.py (see gk_covariance.h). */
#include "gk_covariance.h"

#include <math.h>
#include <string.h>

void gk_covariance_settings_from_array(GkCovarianceSettings *s, const double *v)
{
    s->gyro_noise = v[0];
    s->rate_noise = v[1];
    s->acc_noise = v[2];
    s->acc_correlation_time = v[3];
    s->mag_heading_sigma = v[4];
    s->mag_correlation_time = v[5];
    s->mag_disturbed_factor = v[6];
    s->tilt_sigma_init = v[7];
    s->bias_scale = v[8];
    s->tilt_bias_time = v[9];
    s->tilt_sigma_floor = v[10];
    s->heading_sigma_floor = v[11];
    s->lead_uncertainty = v[12];
    s->mag_rate_sigma = v[13];
}

void gk_covariance_output(const GkCovariance *c, double out[9])
{
    const double ft = c->settings.tilt_sigma_floor * c->settings.tilt_sigma_floor
                      + c->settings.lead_uncertainty * c->settings.lead_uncertainty * c->lead2;
    const double fh = c->settings.heading_sigma_floor * c->settings.heading_sigma_floor;
    memcpy(out, c->P, sizeof c->P);
    out[0] += ft;
    out[4] += ft;
    out[8] += fh;
}

void gk_covariance_init(GkCovariance *c, const GkCovarianceSettings *s, double tau_acc, double tau_mag)
{
    c->settings = *s;
    c->tau_acc = tau_acc;
    c->tau_mag = tau_mag;
    gk_covariance_reset(c);
}

void gk_covariance_reset(GkCovariance *c)
{
    const double s2 = c->settings.tilt_sigma_init * c->settings.tilt_sigma_init;
    memset(c->P, 0, sizeof c->P);
    c->P[0] = c->P[4] = s2;
    c->P[8] = GK_HEADING_VARIANCE_CAP;
    c->t_z = 0.0;
    c->lead2 = 0.0;
    c->ds = -1.0;
    c->ka = 0.0;
}

static void cap(GkCovariance *c)
{
    /* Each axis's variance at most that of an angle uniform on the circle (a gap can push
     * the tilt there too), by scaling its row and column: P stays PSD (_covariance.py). */
    double *P = c->P;
    for (int i = 0; i < 3; i++) {
        const int ii = 4 * i;
        if (P[ii] > GK_HEADING_VARIANCE_CAP) {
            const double d = sqrt(GK_HEADING_VARIANCE_CAP / P[ii]);
            for (int j = 0; j < 3; j++)
                if (j != i) {
                    P[3 * i + j] *= d;
                    P[3 * j + i] = P[3 * i + j];
                }
            P[ii] = GK_HEADING_VARIANCE_CAP;
        }
    }
}

static void heading(GkCovariance *c, double k, bool disturbed, double ds, double w2)
{
    const GkCovarianceSettings *p = &c->settings;
    double *P = c->P;
    const double s = p->mag_heading_sigma * (disturbed ? p->mag_disturbed_factor : 1.0);
    /* The field's heading error grows with the rate (mag_rate_sigma, rad per rad/s). */
    const double s2 = s * s + p->mag_rate_sigma * p->mag_rate_sigma * w2;
    const double a = 1.0 - k;
    P[2] *= a;
    P[5] *= a;
    P[6] = P[2], P[7] = P[5];
    P[8] = a * a * P[8] + k * k * 2.0 * p->mag_correlation_time * s2 / ds;
    c->t_z = 0.0;
    cap(c);
}

static void step(GkCovariance *c, const double R[9], const double Pb[9], double wx, double wy, double wz,
                 double ax, double ay, double az, double g, double dt, double ds, double k_mag,
                 bool mag_disturbed, double lead2, bool heading_unknown, double unseen)
{
    const GkCovarianceSettings *p = &c->settings;
    double *P = c->P;
    c->lead2 = lead2;
    /* 1. prediction */
    if (dt > 0.0) {
        double t[9];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                t[3 * i + j] = R[3 * i] * Pb[j] + R[3 * i + 1] * Pb[3 + j] + R[3 * i + 2] * Pb[6 + j];
        const double sw = p->rate_noise * p->rate_noise * (wx * wx + wy * wy + wz * wz);
        const double dh = sqrt(2.0 * p->tilt_bias_time);
        const double dz = sqrt(2.0 * (c->tau_mag + c->t_z));
        const double d[3] = {dh, dh, dz};
        const double g2 = p->gyro_noise * p->gyro_noise;
        for (int i = 0; i < 3; i++)
            for (int j = i; j < 3; j++) {
                double m = p->bias_scale * (t[3 * i] * R[3 * j] + t[3 * i + 1] * R[3 * j + 1] + t[3 * i + 2] * R[3 * j + 2]);
                if (i == j)
                    m = g2 + sw + d[i] * d[i] * m;
                else
                    m = d[i] * d[j] * m;
                P[3 * i + j] += dt * m;
                if (i != j)
                    P[3 * j + i] = P[3 * i + j];
            }
        if (unseen > 0.0) {
            /* A gap: the turn in the unseen time is unknown; one sigma is the turn at the
             * rate the sensor has now (_covariance.py step's unseen). */
            const double v = (wx * wx + wy * wy + wz * wz) * unseen * unseen;
            P[0] += v;
            P[4] += v;
            P[8] += v;
        }
    }
    /* 2. tilt correction */
    if (ds != c->ds) {
        c->ds = ds;
        c->ka = 1.0 - exp(-ds / c->tau_acc);
    }
    const double ka = c->ka;
    if (g > 1e-9) {
        const double ex = R[0] * ax + R[1] * ay + R[2] * az;
        const double ey = R[3] * ax + R[4] * ay + R[5] * az;
        const double ez = R[6] * ax + R[7] * ay + R[8] * az - g;
        const double r_a = p->acc_correlation_time * (ex * ex + ey * ey + ez * ez + p->acc_noise * p->acc_noise)
                           / (g * g);
        const double a = 1.0 - ka;
        P[0] *= a * a;
        P[4] *= a * a;
        P[1] *= a * a;
        P[3] = P[1];
        P[2] *= a;
        P[5] *= a;
        P[6] = P[2], P[7] = P[5];
        const double n = ka * ka * r_a / ds;
        P[0] += n;
        P[4] += n;
    }
    /* 3. heading correction; heading unknown while the online calibration has not
     * converged (_covariance.py step's heading_unknown) */
    if (heading_unknown) {
        P[2] = P[5] = P[6] = P[7] = 0.0;
        P[8] = GK_HEADING_VARIANCE_CAP;
        c->t_z = 0.0;
    } else if (k_mag > 0.0) {
        heading(c, k_mag, mag_disturbed, ds, wx * wx + wy * wy + wz * wz);
    } else {
        c->t_z += dt;
    }
    cap(c);
}

void gk_covariance_track(GkCovariance *c, const GkRobust *f, const double gyr[3], const double acc[3], double dt,
                         bool started)
{
    const double gx = gyr[0], gy = gyr[1], gz = gyr[2], ax = acc[0], ay = acc[1], az = acc[2];
    if (isnan(gx) || isnan(gy) || isnan(gz) || isnan(ax) || isnan(ay) || isnan(az) || !f->initialised)
        return;
    if (!started) {
        gk_covariance_reset(c);
        if (f->mag_k > 0.0 && !f->mag_k_unknown)
            heading(c, f->mag_k, false, f->dt_c, 0.0);
        return;
    }
    /* Rotation matrix of q_a * q_g, as gimbalkit.quat.to_matrix_s writes it. */
    const GkQuaternion q = gk_quat_multiply(f->qa, f->qg);
    const double w = q.w, x = q.x, y = q.y, z = q.z;
    const double R[9] = {1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z),       2.0 * (x * z + w * y),
                         2.0 * (x * y + w * z),       1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
                         2.0 * (x * z - w * y),       2.0 * (y * z + w * x),       1.0 - 2.0 * (x * x + y * y)};
    const double *af = f->acc_lp.y, *E = f->err_cov;
    const double Pb[9] = {E[0], E[1], E[2], E[6], E[7], E[8], E[12], E[13], E[14]}; /* the bias block */
    double rate[3];
    gk_robust_rate(f, gx, gy, gz, rate);
    step(c, R, Pb, rate[0], rate[1], rate[2], ax, ay, az,
         sqrt(af[0] * af[0] + af[1] * af[1] + af[2] * af[2]), dt, f->dt_c, f->mag_k, f->mag_k_disturbed,
         (f->lead_x * f->lead_x + f->lead_y * f->lead_y) * (f->settings.tau_acc * f->settings.tau_acc),
         f->mag_k_unknown, dt > f->max_dt ? dt - f->dt : 0.0);
}
