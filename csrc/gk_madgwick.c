#include "gk_madgwick.h"

#include <math.h>

#include "gk_classic.h"

void gk_madgwick_init(GkMadgwick *f, const GkMadgwickSettings *settings)
{
    f->settings = *settings;
    gk_madgwick_reset(f);
}

void gk_madgwick_reset(GkMadgwick *f)
{
    f->q = GK_QUAT_IDENTITY;
    f->initialised = false;
}

/* J^T f of the objective for unit a (and m when `with_mag`), madgwick.gradient. */
static GkQuaternion gradient(GkQuaternion q, double ax, double ay, double az, bool with_mag,
                             double mx, double my, double mz)
{
    const double w = q.w, x = q.x, y = q.y, z = q.z;
    /* Gravity rows: third row of R(q) minus a (report eq. 25). */
    const double f0 = 2.0 * (x * z - w * y) - ax;
    const double f1 = 2.0 * (w * x + y * z) - ay;
    const double f2 = 1.0 - 2.0 * (x * x + y * y) - az;
    double gw = -2.0 * y * f0 + 2.0 * x * f1;
    double gx = 2.0 * z * f0 + 2.0 * w * f1 - 4.0 * x * f2;
    double gy = -2.0 * w * f0 + 2.0 * z * f1 - 4.0 * y * f2;
    double gz = 2.0 * x * f0 + 2.0 * y * f1;
    if (with_mag) {
        /* Field in the earth frame h = q m q*, ENU reference b = (0, |h_xy|, h_z). */
        const GkVector h = gk_quat_rotate((GkQuaternion){w, x, y, z}, (GkVector){mx, my, mz});
        const double hx = h.x, hy = h.y, hz = h.z;
        const double by = sqrt(hx * hx + hy * hy);
        const double bz = hz;
        const double f3 = 2.0 * by * (x * y + w * z) + 2.0 * bz * (x * z - w * y) - mx;
        const double f4 = by * (1.0 - 2.0 * (x * x + z * z)) + 2.0 * bz * (y * z + w * x) - my;
        const double f5 = 2.0 * by * (y * z - w * x) + bz * (1.0 - 2.0 * (x * x + y * y)) - mz;
        gw += (2.0 * by * z - 2.0 * bz * y) * f3 + 2.0 * bz * x * f4 - 2.0 * by * x * f5;
        gx += ((2.0 * by * y + 2.0 * bz * z) * f3 + (-4.0 * by * x + 2.0 * bz * w) * f4
               + (-2.0 * by * w - 4.0 * bz * x) * f5);
        gy += (2.0 * by * x - 2.0 * bz * w) * f3 + 2.0 * bz * z * f4 + (2.0 * by * z - 4.0 * bz * y) * f5;
        gz += (2.0 * by * w + 2.0 * bz * x) * f3 + (-4.0 * by * z + 2.0 * bz * y) * f4 + 2.0 * by * y * f5;
    }
    return (GkQuaternion){gw, gx, gy, gz};
}

GK_CLONES_VEX
void gk_madgwick_update(GkMadgwick *f, const double gyr[3], const double acc[3],
                        const double *mag, double dt, bool predict)
{
    if (!gk_classic_accept(&f->q, &f->initialised, gyr, acc, mag))
        return;
    const GkQuaternion q = f->q;
    double w = q.w, x = q.x, y = q.y, z = q.z;
    const double gx = gyr[0], gy = gyr[1], gz = gyr[2];
    double ax = acc[0], ay = acc[1], az = acc[2];
    /* q_dot from the gyroscope, 1/2 q * (0, omega) (report eq. 12). */
    double dw = 0.0, dx = 0.0, dy = 0.0, dz = 0.0; /* duplicate time: the gradient step alone */
    if (predict) {
        dw = 0.5 * (-x * gx - y * gy - z * gz);
        dx = 0.5 * (w * gx + y * gz - z * gy);
        dy = 0.5 * (w * gy - x * gz + z * gx);
        dz = 0.5 * (w * gz + x * gy - y * gx);
    }
    const double na = sqrt(ax * ax + ay * ay + az * az);
    if (na > 0.0) {
        ax = ax / na, ay = ay / na, az = az / na;
        GkQuaternion s;
        double nm = 0.0;
        if (mag)
            nm = sqrt(mag[0] * mag[0] + mag[1] * mag[1] + mag[2] * mag[2]);
        if (mag && nm > 0.0)
            s = gradient(q, ax, ay, az, true, mag[0] / nm, mag[1] / nm, mag[2] / nm);
        else
            s = gradient(q, ax, ay, az, false, 0.0, 0.0, 0.0);
        const double ns = sqrt(s.w * s.w + s.x * s.x + s.y * s.y + s.z * s.z);
        if (ns > 0.0) {
            /* q_dot = q_dot_omega - beta grad / |grad| (eq. 42-43). */
            const double k = f->settings.beta / ns;
            dw -= k * s.w;
            dx -= k * s.x;
            dy -= k * s.y;
            dz -= k * s.z;
        }
    }
    w += dw * dt;
    x += dx * dt;
    y += dy * dt;
    z += dz * dt;
    f->q = gk_quat_normalise((GkQuaternion){w, x, y, z});
}
