/* Quaternion complementary filter: gyro prediction, fractional tilt correction in the
 * earth frame with Valenti's adaptive gain, heading-only magnetometer correction.
 * Reference implementation and derivation: gimbalkit/filters/complementary.py. */
#ifndef GK_COMPLEMENTARY_H
#define GK_COMPLEMENTARY_H

#include <stdbool.h>

#include "gk_quat.h"

typedef struct {
    double tau_acc;       /* time constant of the tilt correction, s */
    double tau_mag;       /* time constant of the heading correction, s */
    double gravity;       /* magnitude of gravity, m/s^2 */
    double acc_gate_low;  /* relative |a| error up to which the tilt gain is full */
    double acc_gate_high; /* relative |a| error from which the tilt gain is zero */
} GkComplementarySettings;

typedef struct {
    GkComplementarySettings settings;
    GkQuaternion q; /* sensor-to-ENU */
    bool initialised;
    double gain_dt; /* dt the two gains below were derived for, s (0: none yet) */
    double k_acc, k_mag;
} GkComplementary;

void gk_complementary_init(GkComplementary *f, const GkComplementarySettings *settings);
void gk_complementary_reset(GkComplementary *f);
/* One sample: gyr rad/s, acc m/s^2, mag uT or NULL (6D), dt s in (0, max_dt]; predict
 * false at a duplicate time (dt then the nominal period): the correction alone. The
 * caller applies the timing rules of gimbalkit/filters/base.py (gk_classic_timing). */
void gk_complementary_update(GkComplementary *f, const double gyr[3], const double acc[3],
                             const double *mag, double dt, bool predict);

#endif /* GK_COMPLEMENTARY_H */
