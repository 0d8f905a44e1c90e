/* Host command parsing and dispatch (PROTOCOL.md, "Frame types, host ->
 * device"), servo clamping and the host-silence park policy. Pure functions
 * over the settings/state structs: the AVR layer performs the actions. */
#ifndef BRIDGE_COMMAND_H
#define BRIDGE_COMMAND_H

#include <stdint.h>

#include "frame.h"
#include "settings.h"

/* ACK.result codes. */
enum {
    ACK_ACCEPTED = 0,
    ACK_CLAMPED = 1,
    ACK_BAD_LENGTH = 2,
    ACK_BAD_VALUE = 3,
    ACK_UNKNOWN_TYPE = 4
};

/* What the caller must do after a command (bit mask). */
enum {
    CMD_SEND_INFO      = 1u << 0,
    CMD_SEND_STATUS    = 1u << 1,
    CMD_APPLY_RATE     = 1u << 2,   /* settings.rate_hz changed: reprogram the sensor */
    CMD_APPLY_SERVOS   = 1u << 3    /* servo.pulse_us changed: reprogram the PWM */
};

typedef struct {
    uint8_t ack[ACK_LEN];           /* ACK payload: cmd_type, result, cmd_seq */
    uint8_t actions;                /* CMD_* bits */
} command_result_t;

/* Handle one decoded host frame. Returns the ACK result code. */
uint8_t command_handle(const bridge_frame_t *cmd, bridge_settings_t *settings,
                       bridge_servo_state_t *servo, command_result_t *result);

/* Clamp a pulse to [min, max]; 0 (off) passes. *clamped is set when it moved. */
uint16_t servo_clamp(uint16_t pulse_us, uint16_t min_us, uint16_t max_us, uint8_t *clamped);

/* The host-silence policy: when armed and now_ms - last_host_ms exceeds
 * host_timeout_ms (wrap-safe), move every output to its safe pulse, set
 * parked and return 1 (the caller reprograms the PWM); else return 0. */
uint8_t servo_check_timeout(bridge_servo_state_t *servo, const bridge_settings_t *settings,
                            uint32_t now_ms, uint32_t last_host_ms);

#endif
