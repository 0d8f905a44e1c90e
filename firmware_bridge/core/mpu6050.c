#include "mpu6050.h"

const uint16_t mpu6050_acc_lsb_per_g[4] = {16384u, 8192u, 4096u, 2048u};
const uint16_t mpu6050_gyr_lsb_per_dps_x10[4] = {1310u, 655u, 328u, 164u};

void mpu6050_decode(const uint8_t raw[MPU6050_DATA_LEN], mpu6050_sample_t *out)
{
    for (uint8_t i = 0; i < 7; i++)
        out->v[i] = (int16_t)(((uint16_t)raw[2 * i] << 8) | raw[2 * i + 1]);
}

void mpu6050_sample6_payload(const mpu6050_sample_t *s, uint8_t payload[14])
{
    for (uint8_t i = 0; i < 7; i++) {
        uint16_t u = (uint16_t)s->v[i];
        payload[2 * i] = (uint8_t)u;
        payload[2 * i + 1] = (uint8_t)(u >> 8);
    }
}

uint16_t mpu6050_rate_for_divider(uint8_t div)
{
    return (uint16_t)(MPU6050_BASE_RATE_HZ / (1u + div));
}

uint8_t mpu6050_divider_for_rate(uint16_t rate_hz, uint16_t max_hz)
{
    if (max_hz < 1u)
        max_hz = 1u;
    if (rate_hz > max_hz)
        rate_hz = max_hz;
    if (rate_hz < 4u)
        return 255u;                     /* slowest the 8-bit divider gives: 3.9 Hz */
    /* Nearest divider: round(base / rate) - 1. */
    uint16_t div = (uint16_t)((MPU6050_BASE_RATE_HZ + rate_hz / 2u) / rate_hz - 1u);
    /* Rounding may land above the ceiling; step down until it fits. */
    while (div < 255u && MPU6050_BASE_RATE_HZ / (1u + div) > max_hz)
        div++;
    return (uint8_t)div;
}
