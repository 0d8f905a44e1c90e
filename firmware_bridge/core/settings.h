/* Bridge settings and the host-visible state they govern, as plain structs
 * with units. No hardware access: the AVR layer applies them. */
#ifndef BRIDGE_SETTINGS_H
#define BRIDGE_SETTINGS_H

#include <stdint.h>

#define BRIDGE_SERVOS 2u

typedef struct {
    uint16_t rate_hz;                       /* Hz, sample rate now in effect (default 200) */
    uint16_t rate_max_hz;                   /* Hz, ceiling from the link budget and sensor */
    uint16_t servo_min_us[BRIDGE_SERVOS];   /* µs, shortest pulse a command may set */
    uint16_t servo_max_us[BRIDGE_SERVOS];   /* µs, longest pulse a command may set */
    uint16_t servo_safe_us[BRIDGE_SERVOS];  /* µs, parked pulse after host silence */
    uint16_t host_timeout_ms;               /* ms of host silence before parking */
    uint32_t baud;                          /* bit/s on the UART */
    uint8_t  acc_fs_sel;                    /* ACCEL_CONFIG AFS_SEL 0..3 (±2..±16 g) */
    uint8_t  gyr_fs_sel;                    /* GYRO_CONFIG FS_SEL 0..3 (±250..±2000 °/s) */
} bridge_settings_t;

typedef struct {
    uint16_t pulse_us[BRIDGE_SERVOS];       /* µs now on each output, 0 = off */
    uint8_t  armed;                         /* a SET_SERVOS arrived and was not yet parked */
    uint8_t  parked;                        /* parked by the host-silence timeout */
} bridge_servo_state_t;

/* Counters reported in STATUS; never reset while running. */
typedef struct {
    uint32_t twi_errors;                    /* failed sensor transactions */
    uint32_t tx_overruns;                   /* frames not queued: TX ring full */
    uint32_t dropped_samples;               /* data-ready events with no sample sent */
    uint32_t rx_errors;                     /* host frames rejected */
    uint8_t  twi_recoveries;                /* bus recoveries, saturating at 255 */
    uint8_t  recovered_since_status;        /* STATUS.flags bit 1 */
    uint8_t  sensor_fault;                  /* sensor missing or not answering */
} bridge_counters_t;

#endif
