/* Payloads of the device's INFO and STATUS frames (PROTOCOL.md tables). */
#ifndef BRIDGE_REPORT_H
#define BRIDGE_REPORT_H

#include <stdint.h>

#include "frame.h"
#include "settings.h"

#define FW_MAJOR 1u
#define FW_MINOR 0u
#define FW_PATCH 0u

/* INFO.flags / STATUS.flags bits. */
#define INFO_HAS_MAG       0x01u
#define INFO_HAS_SERVOS    0x02u
#define INFO_SENSOR_FAULT  0x04u
#define STATUS_PARKED      0x01u
#define STATUS_RECOVERED   0x02u
#define STATUS_SENSOR_FAULT 0x04u

void report_info(uint8_t chip_id, uint8_t sensor_fault, uint8_t reset_cause,
                 const bridge_settings_t *s, uint8_t payload[INFO_LEN]);

/* Clears counters->recovered_since_status (it reports "since last status"). */
void report_status(bridge_counters_t *c, const bridge_servo_state_t *servo,
                   uint8_t payload[STATUS_LEN]);

#endif
