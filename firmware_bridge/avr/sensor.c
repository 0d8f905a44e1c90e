#include "sensor.h"

#include "mpu6050.h"
#include "twi.h"

static void failed(sensor_t *s, bridge_counters_t *c, uint32_t now_ms)
{
    c->twi_errors++;
    if (++s->consecutive_errors >= SENSOR_MAX_CONSECUTIVE_ERRORS && s->state == SENSOR_RUNNING) {
        s->state = SENSOR_FAILED;
        s->deadline_ms = now_ms;             /* clear the bus on the next service */
    }
}

void sensor_begin(sensor_t *s, bridge_counters_t *c, uint32_t now_ms)
{
    uint8_t id = 0;
    s->consecutive_errors = 0;
    if (twi_read(MPU6050_ADDR, MPU6050_WHO_AM_I, &id, 1) != TWI_OK) {
        c->twi_errors++;
        id = 0;
    }
    s->chip_id = id;
    if (id != MPU6050_WHO_AM_I_VAL ||
        twi_write_reg(MPU6050_ADDR, MPU6050_PWR_MGMT_1, MPU6050_RESET) != TWI_OK) {
        if (id == MPU6050_WHO_AM_I_VAL)
            c->twi_errors++;
        c->sensor_fault = 1;
        s->state = SENSOR_FAILED;
        s->deadline_ms = now_ms + SENSOR_RETRY_MS;
        return;
    }
    s->state = SENSOR_RESETTING;
    s->deadline_ms = now_ms + MPU6050_RESET_WAIT_MS;
}

static uint8_t configure(const bridge_settings_t *cfg)
{
    const uint8_t regs[][2] = {
        {MPU6050_PWR_MGMT_1, MPU6050_CLK_PLL_GYRO_X},     /* wake, PLL clock */
        {MPU6050_CONFIG, MPU6050_DLPF_44HZ},              /* 1 kHz base rate */
        {MPU6050_SMPLRT_DIV, mpu6050_divider_for_rate(cfg->rate_hz, cfg->rate_max_hz)},
        {MPU6050_GYRO_CONFIG, (uint8_t)(cfg->gyr_fs_sel << MPU6050_FS_SHIFT)},
        {MPU6050_ACCEL_CONFIG, (uint8_t)(cfg->acc_fs_sel << MPU6050_FS_SHIFT)},
        {MPU6050_INT_PIN_CFG, 0x00},                      /* active high, 50 µs pulse */
        {MPU6050_INT_ENABLE, MPU6050_DATA_RDY_EN},
    };
    for (uint8_t i = 0; i < sizeof regs / sizeof regs[0]; i++)
        if (twi_write_reg(MPU6050_ADDR, regs[i][0], regs[i][1]) != TWI_OK)
            return 0;
    return 1;
}

void sensor_service(sensor_t *s, const bridge_settings_t *cfg, bridge_counters_t *c,
                    uint32_t now_ms)
{
    if (s->state == SENSOR_RUNNING || (int32_t)(now_ms - s->deadline_ms) < 0)
        return;
    if (s->state == SENSOR_RESETTING) {
        if (configure(cfg)) {
            s->state = SENSOR_RUNNING;
            s->consecutive_errors = 0;
            c->sensor_fault = 0;
            if (s->recovering)
                c->recovered_since_status = 1;
            s->recovering = 0;
        } else {
            c->twi_errors++;
            c->sensor_fault = 1;
            s->state = SENSOR_FAILED;
            s->deadline_ms = now_ms + SENSOR_RETRY_MS;
        }
        return;
    }
    /* SENSOR_FAILED: clear the bus (a slave may hold SDA low mid-byte), then
     * bring the sensor up from reset. No MCU reset is involved. */
    twi_bus_clear();
    s->recovering = 1;
    if (c->twi_recoveries < 255u)
        c->twi_recoveries++;
    sensor_begin(s, c, now_ms);
}

uint8_t sensor_read(sensor_t *s, bridge_counters_t *c, uint8_t raw[14], uint32_t now_ms)
{
    if (s->state != SENSOR_RUNNING)
        return 0;
    if (twi_read(MPU6050_ADDR, MPU6050_ACCEL_XOUT_H, raw, MPU6050_DATA_LEN) != TWI_OK) {
        failed(s, c, now_ms);
        return 0;
    }
    s->consecutive_errors = 0;
    return 1;
}

void sensor_apply_rate(sensor_t *s, const bridge_settings_t *cfg, bridge_counters_t *c,
                       uint32_t now_ms)
{
    if (s->state != SENSOR_RUNNING)
        return;                              /* configure() applies it on bring-up */
    uint8_t div = mpu6050_divider_for_rate(cfg->rate_hz, cfg->rate_max_hz);
    if (twi_write_reg(MPU6050_ADDR, MPU6050_SMPLRT_DIV, div) != TWI_OK)
        failed(s, c, now_ms);
}
