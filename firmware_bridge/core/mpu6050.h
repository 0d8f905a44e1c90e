/* MPU-6050 register map and sample decoding (InvenSense MPU-6000/6050
 * Register Map and Descriptions, RM-MPU-6000A-00 rev. 4.2). No bus access. */
#ifndef BRIDGE_MPU6050_H
#define BRIDGE_MPU6050_H

#include <stdint.h>

#define MPU6050_ADDR          0x68u  /* AD0 low; 0x69 with AD0 high */
#define MPU6050_WHO_AM_I_VAL  0x68u

/* Registers (register map §3). */
enum {
    MPU6050_SMPLRT_DIV   = 0x19, /* sample rate = base / (1 + div) */
    MPU6050_CONFIG       = 0x1A, /* DLPF_CFG in bits 2:0 */
    MPU6050_GYRO_CONFIG  = 0x1B, /* FS_SEL in bits 4:3 */
    MPU6050_ACCEL_CONFIG = 0x1C, /* AFS_SEL in bits 4:3 */
    MPU6050_INT_PIN_CFG  = 0x37,
    MPU6050_INT_ENABLE   = 0x38, /* bit 0 DATA_RDY_EN */
    MPU6050_INT_STATUS   = 0x3A, /* bit 0 DATA_RDY_INT, cleared by reading */
    MPU6050_ACCEL_XOUT_H = 0x3B, /* 14 bytes: acc xyz, temp, gyr xyz, big-endian */
    MPU6050_PWR_MGMT_1   = 0x6B, /* 0x80 DEVICE_RESET, 0x40 SLEEP, CLKSEL 2:0 */
    MPU6050_WHO_AM_I     = 0x75
};

#define MPU6050_DATA_LEN        14u
#define MPU6050_RESET           0x80u
#define MPU6050_CLK_PLL_GYRO_X  0x01u /* recommended clock source (PS §6.2) */
#define MPU6050_RESET_WAIT_MS   100u  /* wait after DEVICE_RESET (RM §4.28) */
#define MPU6050_DLPF_44HZ       0x03u /* DLPF_CFG 3: gyro 42 Hz, base rate 1 kHz */
#define MPU6050_DATA_RDY_EN     0x01u
/* With the DLPF on (DLPF_CFG 1..6) the gyroscope output rate is 1 kHz. */
#define MPU6050_BASE_RATE_HZ    1000u
#define MPU6050_FS_SHIFT        3u

/* Sensitivity per full-scale selection 0..3 (PS §6.1, §6.2). */
extern const uint16_t mpu6050_acc_lsb_per_g[4];        /* 16384 ... 2048 */
extern const uint16_t mpu6050_gyr_lsb_per_dps_x10[4];  /* 1310 ... 164 */

/* Counts in register order: acc x y z, temp, gyr x y z. */
typedef struct {
    int16_t v[7];
} mpu6050_sample_t;

/* Decode the 14 big-endian data bytes starting at ACCEL_XOUT_H. */
void mpu6050_decode(const uint8_t raw[MPU6050_DATA_LEN], mpu6050_sample_t *out);

/* SAMPLE6 payload: the same seven int16 re-sent little-endian. */
void mpu6050_sample6_payload(const mpu6050_sample_t *s, uint8_t payload[14]);

/* SMPLRT_DIV giving the rate nearest to rate_hz (1..1000 Hz) that does not
 * exceed max_hz (a max_hz under 1 is treated as 1). */
uint8_t mpu6050_divider_for_rate(uint16_t rate_hz, uint16_t max_hz);

/* Sample rate, Hz, that a divider gives (rounded down to a whole Hz). */
uint16_t mpu6050_rate_for_divider(uint8_t div);

#endif
