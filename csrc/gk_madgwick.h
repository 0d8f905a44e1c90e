/* Madgwick's gradient-descent orientation filter (IMU and MARG), ENU reference field.
 * Reference implementation and derivation: gimbalkit/filters/madgwick.py
 * (S. O. H. Madgwick, University of Bristol report, 2010). */
#ifndef GK_MADGWICK_H
#define GK_MADGWICK_H

#include <stdbool.h>

#include "gk_quat.h"

typedef struct {
    double beta; /* gain of the gradient-descent correction, rad/s */
} GkMadgwickSettings;

typedef struct {
    GkMadgwickSettings settings;
    GkQuaternion q; /* sensor-to-ENU */
    bool initialised;
} GkMadgwick;

void gk_madgwick_init(GkMadgwick *f, const GkMadgwickSettings *settings);
void gk_madgwick_reset(GkMadgwick *f);
/* One sample: gyr rad/s, acc m/s^2, mag uT or NULL (6D), dt s in (0, max_dt]; predict
 * false at a duplicate time (dt then the nominal period): the correction alone. The
 * caller applies the timing rules of gimbalkit/filters/base.py (gk_classic_timing). */
void gk_madgwick_update(GkMadgwick *f, const double gyr[3], const double acc[3],
                        const double *mag, double dt, bool predict);

#endif /* GK_MADGWICK_H */
