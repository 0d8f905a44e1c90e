/* The MPU-6050 on the TWI bus: bring-up, sampling, and the recovery state
 * machine (probe -> reset -> wait 100 ms -> configure -> running; three
 * failed transactions in a row -> bus clear -> reset again). Non-blocking:
 * the main loop keeps serving the host and the servos meanwhile. */
#ifndef BRIDGE_SENSOR_H
#define BRIDGE_SENSOR_H

#include <stdint.h>

#include "settings.h"

#define SENSOR_MAX_CONSECUTIVE_ERRORS 3u
#define SENSOR_RETRY_MS 250u     /* between recovery attempts while it fails */

typedef enum {
    SENSOR_RESETTING = 0,        /* DEVICE_RESET written, waiting out the 100 ms */
    SENSOR_RUNNING,
    SENSOR_FAILED                /* waiting to clear the bus and retry */
} sensor_state_t;

typedef struct {
    uint8_t state;               /* sensor_state_t */
    uint8_t chip_id;             /* last WHO_AM_I read, 0 when none answered */
    uint8_t consecutive_errors;
    uint8_t recovering;          /* a bus clear ran since the last good bring-up */
    uint32_t deadline_ms;        /* clock_millis() when the current wait ends */
} sensor_t;

/* Probe WHO_AM_I and start the reset; counts failures in c. */
void sensor_begin(sensor_t *s, bridge_counters_t *c, uint32_t now_ms);

/* Advance the state machine; call every loop. */
void sensor_service(sensor_t *s, const bridge_settings_t *cfg, bridge_counters_t *c,
                    uint32_t now_ms);

/* Read one sample's 14 data bytes; returns 1 on success. A failure is
 * counted, and the third in a row starts a recovery. */
uint8_t sensor_read(sensor_t *s, bridge_counters_t *c, uint8_t raw[14], uint32_t now_ms);

/* Reprogram the sample-rate divider of a running sensor. */
void sensor_apply_rate(sensor_t *s, const bridge_settings_t *cfg, bridge_counters_t *c,
                       uint32_t now_ms);

#endif
