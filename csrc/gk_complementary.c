#include "gk_complementary.h"

#include <math.h>

#include "gk_classic.h"

void gk_complementary_init(GkComplementary *f, const GkComplementarySettings *settings)
{
    f->settings = *settings;
    f->gain_dt = 0.0;
    gk_complementary_reset(f);
}

void gk_complementary_reset(GkComplementary *f)
{
    f->q = GK_QUAT_IDENTITY;
    f->initialised = false;
}

GK_CLONES_VEX
void gk_complementary_update(GkComplementary *f, const double gyr[3], const double acc[3],
                             const double *mag, double dt, bool predict)
{
    if (!gk_classic_accept(&f->q, &f->initialised, gyr, acc, mag))
        return;
    const GkComplementarySettings *p = &f->settings;
    if (f->gain_dt != dt) {
        /* First-order low-pass gains 1 - exp(-dt / tau), cached per dt. */
        f->gain_dt = dt;
        f->k_acc = 1.0 - exp(-dt / p->tau_acc);
        f->k_mag = 1.0 - exp(-dt / p->tau_mag);
    }
    const double ka = f->k_acc, km = f->k_mag;
    const double ax = acc[0], ay = acc[1], az = acc[2];
    GkQuaternion q = f->q;
    if (predict) { /* skipped at a duplicate time: the corrections alone */
        /* 1. prediction q * exp(omega dt / 2), not renormalised until the end. */
        const double rx = gyr[0] * dt, ry = gyr[1] * dt, rz = gyr[2] * dt;
        const double theta = sqrt(rx * rx + ry * ry + rz * rz);
        const double k = theta > 0.0 ? sin(0.5 * theta) / theta : 0.5;
        const double c = cos(0.5 * theta);
        q = gk_quat_multiply(q, (GkQuaternion){c, rx * k, ry * k, rz * k});
    }
    const double na = sqrt(ax * ax + ay * ay + az * az);
    const double err = fabs(na - p->gravity) / p->gravity;
    double ka_eff;
    if (err <= p->acc_gate_low)
        ka_eff = ka;
    else if (err < p->acc_gate_high)
        ka_eff = ka * (p->acc_gate_high - err) / (p->acc_gate_high - p->acc_gate_low);
    else
        ka_eff = 0.0;
    if (na > 0.0) {
        /* 2. tilt: g = q a q* should be up; turn a fraction ka_eff of the way, about the
         * horizontal axis g x z, in the earth frame. */
        const double w = q.w, x = q.x, y = q.y, z = q.z;
        const double tx = 2.0 * (y * az - z * ay);
        const double ty = 2.0 * (z * ax - x * az);
        const double tz = 2.0 * (x * ay - y * ax);
        const double g0 = (ax + w * tx + (y * tz - z * ty)) / na;
        const double g1 = (ay + w * ty + (z * tx - x * tz)) / na;
        const double g2 = (az + w * tz + (x * ty - y * tx)) / na;
        const double sn = sqrt(g0 * g0 + g1 * g1); /* |g x z| = sin(angle) */
        if (sn > 0.0 && ka_eff > 0.0) {
            const double half = 0.5 * ka_eff * atan2(sn, g2);
            const double s = sin(half) / sn;
            const double dw = cos(half), dx = g1 * s, dy = -g0 * s;
            q = (GkQuaternion){dw * w - dx * x - dy * y, dw * x + dx * w + dy * z,
                               dw * y - dx * z + dy * w, dw * z + dx * y - dy * x};
        }
        if (mag) {
            /* 3. heading: h = q m q*, turn about the vertical by km atan2(h_x, h_y). */
            const double mx = mag[0], my = mag[1], mz = mag[2];
            const double w2 = q.w, x2 = q.x, y2 = q.y, z2 = q.z;
            const GkVector h = gk_quat_rotate(q, (GkVector){mx, my, mz});
            const double hx = h.x, hy = h.y;
            if (hx != 0.0 || hy != 0.0) {
                const double half = 0.5 * km * atan2(hx, hy);
                const double dw = cos(half), dz = sin(half);
                q = (GkQuaternion){dw * w2 - dz * z2, dw * x2 - dz * y2, dw * y2 + dz * x2,
                                   dw * z2 + dz * w2};
            }
        }
    }
    f->q = gk_quat_normalise(q);
}
