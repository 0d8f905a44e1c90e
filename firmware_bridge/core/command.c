#include "command.h"

#include "mpu6050.h"

uint16_t servo_clamp(uint16_t pulse_us, uint16_t min_us, uint16_t max_us, uint8_t *clamped)
{
    if (pulse_us == 0u)
        return 0u;
    if (pulse_us < min_us) {
        *clamped = 1;
        return min_us;
    }
    if (pulse_us > max_us) {
        *clamped = 1;
        return max_us;
    }
    return pulse_us;
}

static uint8_t set_rate(const bridge_frame_t *cmd, bridge_settings_t *s, uint8_t *actions)
{
    uint16_t want = get_u16le(cmd->payload);
    if (want == 0u)
        return ACK_BAD_VALUE;
    uint8_t div = mpu6050_divider_for_rate(want, s->rate_max_hz);
    s->rate_hz = mpu6050_rate_for_divider(div);
    *actions |= CMD_APPLY_RATE | CMD_SEND_INFO;
    /* Above the budget (or under the sensor's slowest rate) is "clamped";
     * rounding to the divider grid is not (PROTOCOL.md, SET_RATE). */
    if (want > s->rate_max_hz || want < mpu6050_rate_for_divider(255u))
        return ACK_CLAMPED;
    return ACK_ACCEPTED;
}

static uint8_t set_servos(const bridge_frame_t *cmd, const bridge_settings_t *s,
                          bridge_servo_state_t *servo, uint8_t *actions)
{
    uint8_t clamped = 0;
    for (uint8_t i = 0; i < BRIDGE_SERVOS; i++)
        servo->pulse_us[i] = servo_clamp(get_u16le(&cmd->payload[2 * i]),
                                         s->servo_min_us[i], s->servo_max_us[i], &clamped);
    servo->armed = 1;
    servo->parked = 0;
    *actions |= CMD_APPLY_SERVOS;
    return clamped ? ACK_CLAMPED : ACK_ACCEPTED;
}

uint8_t command_handle(const bridge_frame_t *cmd, bridge_settings_t *settings,
                       bridge_servo_state_t *servo, command_result_t *result)
{
    uint8_t code;
    uint8_t actions = 0;
    int want = frame_payload_len(cmd->type);
    uint8_t is_command = cmd->type == FRAME_SET_RATE || cmd->type == FRAME_REQUEST_INFO ||
                         cmd->type == FRAME_SET_SERVOS || cmd->type == FRAME_REQUEST_STATUS;

    if (!is_command)
        code = ACK_UNKNOWN_TYPE;
    else if (want != (int)cmd->len)
        code = ACK_BAD_LENGTH;
    else {
        switch (cmd->type) {
        case FRAME_SET_RATE:
            code = set_rate(cmd, settings, &actions);
            break;
        case FRAME_SET_SERVOS:
            code = set_servos(cmd, settings, servo, &actions);
            break;
        case FRAME_REQUEST_INFO:
            code = ACK_ACCEPTED;
            actions |= CMD_SEND_INFO;
            break;
        default: /* FRAME_REQUEST_STATUS */
            code = ACK_ACCEPTED;
            actions |= CMD_SEND_STATUS;
            break;
        }
    }
    result->ack[0] = cmd->type;
    result->ack[1] = code;
    put_u16le(&result->ack[2], cmd->seq);
    result->actions = actions;
    return code;
}

uint8_t servo_check_timeout(bridge_servo_state_t *servo, const bridge_settings_t *settings,
                            uint32_t now_ms, uint32_t last_host_ms)
{
    if (!servo->armed || (uint32_t)(now_ms - last_host_ms) <= settings->host_timeout_ms)
        return 0;
    for (uint8_t i = 0; i < BRIDGE_SERVOS; i++)
        servo->pulse_us[i] = settings->servo_safe_us[i];
    servo->armed = 0;
    servo->parked = 1;
    return 1;
}
