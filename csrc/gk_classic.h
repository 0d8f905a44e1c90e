/* What the classic filters (Madgwick, Mahony, complementary) share: the start from
 * one accelerometer (and magnetometer) sample, and the sample gate that skips
 * non-finite samples and initialises on the first usable one.
 * Reference: gimbalkit/filters/_classic.py (initial_orientation, ScalarFilter._sample). */
#ifndef GK_CLASSIC_H
#define GK_CLASSIC_H

#include <stdbool.h>

#include "gk_quat.h"

/* Sensor-to-ENU orientation from a specific force `acc` (points up at rest) and an
 * optional field `mag` (NULL in 6D; its horizontal part points north). Returns false,
 * leaving *q alone, when acc is zero. Without a usable field the heading is that of
 * the shortest rotation taking the measured up direction to +z. */
bool gk_initial_orientation(const double acc[3], const double *mag, GkQuaternion *q);

/* The sample gate: false for a sample with NaN or infinity anywhere (skipped, state
 * kept) and for the sample that initialises *q (or fails to: zero acc); true when the
 * filter should run its step on the sample. */
bool gk_classic_accept(GkQuaternion *q, bool *initialised, const double gyr[3],
                       const double acc[3], const double *mag);

/* The timing rules of gimbalkit/filters/base.py for a step dt >= 0 (the caller refuses
 * negative and non-finite ones): returns the step to take and sets *predict. A gap
 * (dt > max_dt) is one nominal period dt_nominal; a duplicate time (dt == 0) is the
 * correction alone (*predict false) over dt_nominal. */
static inline double gk_classic_timing(double dt, double dt_nominal, double max_dt, bool *predict)
{
    *predict = true;
    if (dt > max_dt)
        return dt_nominal;
    if (dt == 0.0) {
        *predict = false;
        return dt_nominal;
    }
    return dt;
}

#endif /* GK_CLASSIC_H */
