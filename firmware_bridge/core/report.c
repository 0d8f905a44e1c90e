#include "report.h"

#include "mpu6050.h"

void report_info(uint8_t chip_id, uint8_t sensor_fault, uint8_t reset_cause,
                 const bridge_settings_t *s, uint8_t p[INFO_LEN])
{
    p[0] = chip_id;
    p[1] = (uint8_t)(INFO_HAS_SERVOS | (sensor_fault ? INFO_SENSOR_FAULT : 0u));
    put_u16le(&p[2], s->rate_hz);
    put_u16le(&p[4], mpu6050_acc_lsb_per_g[s->acc_fs_sel & 3u]);
    put_u16le(&p[6], mpu6050_gyr_lsb_per_dps_x10[s->gyr_fs_sel & 3u]);
    put_u16le(&p[8], 0u);                      /* no magnetometer on an MPU-6050 */
    p[10] = FW_MAJOR;
    p[11] = FW_MINOR;
    p[12] = FW_PATCH;
    p[13] = reset_cause;
    put_u16le(&p[14], (uint16_t)(s->baud / 100u));
}

void report_status(bridge_counters_t *c, const bridge_servo_state_t *servo,
                   uint8_t p[STATUS_LEN])
{
    put_u32le(&p[0], c->twi_errors);
    put_u32le(&p[4], c->tx_overruns);
    put_u32le(&p[8], c->dropped_samples);
    put_u32le(&p[12], c->rx_errors);
    put_u16le(&p[16], servo->pulse_us[0]);
    put_u16le(&p[18], servo->pulse_us[1]);
    p[20] = (uint8_t)((servo->parked ? STATUS_PARKED : 0u) |
                      (c->recovered_since_status ? STATUS_RECOVERED : 0u) |
                      (c->sensor_fault ? STATUS_SENSOR_FAULT : 0u));
    p[21] = c->twi_recoveries;
    c->recovered_since_status = 0;
}
