/* The truth the simulated MPU-6050 measures: angular rate (rad/s) and specific
 * force (m/s²) in the sensor frame, from a file of samples (linearly
 * interpolated) or set live over the harness's control channel. */
#ifndef SIM_MOTION_H
#define SIM_MOTION_H

#include <stddef.h>

typedef struct {
    double t;          /* s, simulated time since reset of the simulation */
    double gyr[3];     /* rad/s, sensor frame */
    double acc[3];     /* m/s², sensor frame: +9.81 on the up axis at rest */
} motion_point_t;

typedef struct {
    motion_point_t *points;   /* sorted by t */
    size_t n;
    motion_point_t live;      /* used when n == 0, or after motion_set_live */
    int use_live;
} motion_t;

/* Start flat and still: gyr 0, acc (0, 0, +g). */
void motion_init(motion_t *m);

/* Load "t gx gy gz ax ay az" lines ('#' comments). Returns 0, or -1 with a
 * message naming the file and line on stderr. */
int motion_load(motion_t *m, const char *path);

/* Truth at time t (s); holds the last point after the end. */
void motion_at(const motion_t *m, double t, double gyr[3], double acc[3]);

/* Replace the truth from now on with a constant (live feed). */
void motion_set_live(motion_t *m, const double gyr[3], const double acc[3]);

void motion_free(motion_t *m);

#endif
