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

/* Servo defaults: the nominal hobby-servo range 1000..2000 µs, centre 1500 µs, in a
 * 20 ms (50 Hz) frame; many servos accept 500..2500 µs, so the range is a setting. */
#define BOARD_SERVO_MIN_US   1000u
#define BOARD_SERVO_MAX_US   2000u
#define BOARD_SERVO_SAFE_US  1500u
#define BOARD_HOST_TIMEOUT_MS 500u
#define BOARD_RATE_HZ        200u

/* Full-scale selections: ±500 °/s and ±4 g. */
#define BOARD_GYR_FS_SEL 1u
#define BOARD_ACC_FS_SEL 1u

/* Sample-rate ceiling from the link (PROTOCOL.md, "Link budget"): 80 % of the
 * UART's capacity for SAMPLE6 frames of 26 wire bytes, 10 bits each (8N1), the
 * rest left for INFO/STATUS/ACK; the sensor itself tops out at 1 kHz with its
 * DLPF on. min(1000, floor(0.8 baud / 260)): 1000 Hz at 1 Mbaud, 354 at 115200. */
#define BOARD_LINK_RATE_HZ      ((BRIDGE_BAUD * 8UL) / (10UL * 260UL))
#define BOARD_RATE_MAX_HZ \
    (BOARD_LINK_RATE_HZ < 1000UL ? (uint16_t)BOARD_LINK_RATE_HZ : (uint16_t)1000u)

#endif
