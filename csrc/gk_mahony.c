#include "gk_mahony.h"

#include <math.h>

#include "gk_classic.h"

void gk_mahony_init(GkMahony *f, const GkMahonySettings *settings)
{
    f->settings = *settings;
    gk_mahony_reset(f);
}

void gk_mahony_reset(GkMahony *f)
{
    f->q = GK_QUAT_IDENTITY;
    f->bias = (GkVector){0.0, 0.0, 0.0};
    f->initialised = false;
}

/* min(c, max(-c, v)) with Python's tie rules. */
static inline double clip(double v, double c)
{
    const double lo = v > -c ? v : -c;
    return lo < c ? lo : c;
}

GK_CLONES_VEX
void gk_mahony_update(GkMahony *f, const double gyr[3], const double acc[3], const double *mag,
                      double dt, bool predict)
{
    if (!gk_classic_accept(&f->q, &f->initialised, gyr, acc, mag))
        return;
    const GkMahonySettings *p = &f->settings;
    const double w = f->q.w, x = f->q.x, y = f->q.y, z = f->q.z;
    double bx = f->bias.x, by = f->bias.y, bz = f->bias.z;
    /* duplicate time: the correction alone (no gyro, no bias) */
    double gx = predict ? gyr[0] : 0.0, gy = predict ? gyr[1] : 0.0, gz = predict ? gyr[2] : 0.0;
    double ax = acc[0], ay = acc[1], az = acc[2];
    double ex = 0.0, ey = 0.0, ez = 0.0;
    const double na = sqrt(ax * ax + ay * ay + az * az);
    if (na > 0.0) {
        ax = ax / na, ay = ay / na, az = az / na;
        /* v_hat = R^T (0, 0, 1): third row of R(q). Innovation a x v_hat. */
        const double vx = 2.0 * (x * z - w * y);
        const double vy = 2.0 * (y * z + w * x);
        const double vz = 1.0 - 2.0 * (x * x + y * y);
        ex = ay * vz - az * vy, ey = az * vx - ax * vz, ez = ax * vy - ay * vx;
        if (mag) {
            double mx = mag[0], my = mag[1], mz = mag[2];
            const double nm = sqrt(mx * mx + my * my + mz * mz);
            if (nm > 0.0) {
                mx = mx / nm, my = my / nm, mz = mz / nm;
                /* h = R m; reference (0, |h_xy|, h_z); predicted field R^T reference. */
                const GkVector h = gk_quat_rotate((GkQuaternion){w, x, y, z}, (GkVector){mx, my, mz});
                const double hx = h.x, hy = h.y, hz = h.z;
                const double ry = sqrt(hx * hx + hy * hy);
                const double rz = hz;
                const double ux = ry * 2.0 * (x * y + w * z) + rz * vx;
                const double uy = ry * (1.0 - 2.0 * (x * x + z * z)) + rz * vy;
                const double uz = ry * 2.0 * (y * z - w * x) + rz * vz;
                ex += my * uz - mz * uy;
                ey += mz * ux - mx * uz;
                ez += mx * uy - my * ux;
            }
        }
        if (p->k_i > 0.0) {
            const double c = p->bias_clip;
            bx = clip(bx - p->k_i * ex * dt, c);
            by = clip(by - p->k_i * ey * dt, c);
            bz = clip(bz - p->k_i * ez * dt, c);
            f->bias = (GkVector){bx, by, bz};
        }
        gx += p->k_p * ex;
        gy += p->k_p * ey;
        gz += p->k_p * ez;
    }
    if (predict) {
        gx -= bx;
        gy -= by;
        gz -= bz;
    }
    f->q = gk_quat_integrate(f->q, gx, gy, gz, dt);
}
