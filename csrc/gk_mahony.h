/* Mahony's explicit complementary filter with gyro bias (integral) estimation.
 * Reference implementation and derivation: gimbalkit/filters/mahony.py
 * (Mahony, Hamel, Pflimlin, IEEE TAC 53(5), 2008, Sec. V). */
#ifndef GK_MAHONY_H
#define GK_MAHONY_H

#include <stdbool.h>

#include "gk_quat.h"

typedef struct {
    double k_p;       /* proportional gain, 1/s */
    double k_i;       /* integral gain of the bias estimate, 1/s^2 */
    double bias_clip; /* largest magnitude of each bias component, rad/s */
} GkMahonySettings;

typedef struct {
    GkMahonySettings settings;
    GkQuaternion q; /* sensor-to-ENU */
    GkVector bias;  /* gyro bias estimate, rad/s, sensor frame */
    bool initialised;
} GkMahony;

void gk_mahony_init(GkMahony *f, const GkMahonySettings *settings);
void gk_mahony_reset(GkMahony *f);
/* One sample: gyr rad/s, acc m/s^2, mag uT or NULL (6D), dt s in (0, max_dt]; predict
 * false at a duplicate time (dt then the nominal period): the correction alone. The
 * caller applies the timing rules of gimbalkit/filters/base.py (gk_classic_timing). */
void gk_mahony_update(GkMahony *f, const double gyr[3], const double acc[3], const double *mag,
                      double dt, bool predict);

#endif /* GK_MAHONY_H */
