#include "gk_classic.h"

#include <math.h>

/* Unit quaternion of a rotation matrix: Shepperd's method, largest pivot first. */
static GkQuaternion matrix_to_quat(double r00, double r01, double r02, double r10, double r11,
                                   double r12, double r20, double r21, double r22)
{
    const double tr = r00 + r11 + r22;
    double s, w, x, y, z;
    if (tr > 0.0) {
        s = 2.0 * sqrt(1.0 + tr);
        w = 0.25 * s, x = (r21 - r12) / s, y = (r02 - r20) / s, z = (r10 - r01) / s;
    } else if (r00 > r11 && r00 > r22) {
        s = 2.0 * sqrt(1.0 + r00 - r11 - r22);
        w = (r21 - r12) / s, x = 0.25 * s, y = (r01 + r10) / s, z = (r02 + r20) / s;
    } else if (r11 > r22) {
        s = 2.0 * sqrt(1.0 + r11 - r00 - r22);
        w = (r02 - r20) / s, x = (r01 + r10) / s, y = 0.25 * s, z = (r12 + r21) / s;
    } else {
        s = 2.0 * sqrt(1.0 + r22 - r00 - r11);
        w = (r10 - r01) / s, x = (r02 + r20) / s, y = (r12 + r21) / s, z = 0.25 * s;
    }
    if (w < 0.0)
        w = -w, x = -x, y = -y, z = -z;
    return gk_quat_normalise((GkQuaternion){w, x, y, z});
}

bool gk_initial_orientation(const double acc[3], const double *mag, GkQuaternion *q)
{
    const double ax = acc[0], ay = acc[1], az = acc[2];
    const double na = sqrt(ax * ax + ay * ay + az * az);
    if (!(na > 0.0))
        return false;
    const double ux = ax / na, uy = ay / na, uz = az / na;
    if (mag) {
        const double mx = mag[0], my = mag[1], mz = mag[2];
        /* east = field x up, north = up x east; the rows of R are east, north, up. */
        double ex = my * uz - mz * uy, ey = mz * ux - mx * uz, ez = mx * uy - my * ux;
        const double ne = sqrt(ex * ex + ey * ey + ez * ez);
        const double mn = sqrt(mx * mx + my * my + mz * mz);
        if (ne > 1e-9 * (mn > 1.0 ? mn : 1.0)) {
            ex = ex / ne, ey = ey / ne, ez = ez / ne;
            const double nx = uy * ez - uz * ey, ny = uz * ex - ux * ez, nz = ux * ey - uy * ex;
            *q = matrix_to_quat(ex, ey, ez, nx, ny, nz, ux, uy, uz);
            return true;
        }
    }
    if (uz < -1.0 + 1e-12) {
        *q = (GkQuaternion){0.0, 1.0, 0.0, 0.0}; /* upside down: half turn about x */
        return true;
    }
    /* Shortest arc from u to +z: axis u x z = (uy, -ux, 0), cos(angle) = uz. */
    const double w = 1.0 + uz, x = uy, y = -ux;
    const double n = 1.0 / sqrt(w * w + x * x + y * y);
    *q = (GkQuaternion){w * n, x * n, y * n, 0.0};
    return true;
}

bool gk_classic_accept(GkQuaternion *q, bool *initialised, const double gyr[3],
                       const double acc[3], const double *mag)
{
    if (!(isfinite(gyr[0]) && isfinite(gyr[1]) && isfinite(gyr[2]) && isfinite(acc[0])
          && isfinite(acc[1]) && isfinite(acc[2])))
        return false;
    if (mag && !(isfinite(mag[0]) && isfinite(mag[1]) && isfinite(mag[2])))
        return false;
    if (!*initialised) {
        if (gk_initial_orientation(acc, mag, q))
            *initialised = true;
        return false;
    }
    return true;
}
