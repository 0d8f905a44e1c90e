/* Pin and clock facts of the bridge board: an ATmega328P at 16 MHz (Arduino
 * Uno / Nano class). Arduino pin names in brackets. */
#ifndef BRIDGE_BOARD_H
#define BRIDGE_BOARD_H

#ifndef F_CPU
#define F_CPU 16000000UL   /* Hz, crystal of an Uno / Nano */
#endif

#ifndef BRIDGE_BAUD
#define BRIDGE_BAUD 1000000UL  /* bit/s; 16 MHz / (8 * 2) exactly, 0 % error with U2X */
#endif

/* MPU-6050 INT -> PD2 [D2] = INT0; SDA -> PC4 [A4]; SCL -> PC5 [A5].
 * Servo 0 signal -> PB1 [D9] = OC1A; servo 1 -> PB2 [D10] = OC1B. */
#define BOARD_SDA_BIT   4
#define BOARD_SCL_BIT   5
#define BOARD_SERVO0_BIT 1
#define BOARD_SERVO1_BIT 2
#define BOARD_DRDY_BIT  2

/* Servo defaults: nominal hobby-servo range 1000..2000 µs, centre 1500 µs
 * (shared/reference/hardware.md, PCA9685 section). */
#define BOARD_SERVO_MIN_US   1000u
#define BOARD_SERVO_MAX_US   2000u
#define BOARD_SERVO_SAFE_US  1500u
#define BOARD_HOST_TIMEOUT_MS 500u
#define BOARD_RATE_HZ        200u

/* Full-scale selections: ±500 °/s and ±4 g. */
#define BOARD_GYR_FS_SEL 1u
#define BOARD_ACC_FS_SEL 1u

/* Sample-rate ceiling from the link: one SAMPLE6 wire frame is 26 bytes of 10
 * bits; keep 10 % of the link for INFO/STATUS/ACK and jitter (README,
 * "Link budget"). The sensor itself tops out at 1 kHz with its DLPF on. */
#define BOARD_LINK_FRAMES_PER_S (BRIDGE_BAUD / 260UL)
#define BOARD_LINK_RATE_HZ      ((BOARD_LINK_FRAMES_PER_S * 9UL) / 10UL)
#define BOARD_RATE_MAX_HZ \
    (BOARD_LINK_RATE_HZ < 1000UL ? (uint16_t)BOARD_LINK_RATE_HZ : (uint16_t)1000u)

#endif
