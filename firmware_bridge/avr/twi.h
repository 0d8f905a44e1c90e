/* TWI (I2C) master, polled, with a timeout on every bus step, and the bus
 * clear procedure for a slave that holds SDA low. */
#ifndef BRIDGE_TWI_H
#define BRIDGE_TWI_H

#include <stdint.h>

#define TWI_SCL_HZ      400000UL  /* MPU-6050 fast mode (PS §6.4) */
#define TWI_STEP_TIMEOUT_US 1000u /* one byte at 400 kHz takes 22.5 µs */

typedef enum {
    TWI_OK = 0,
    TWI_ERR_NACK,      /* address or data not acknowledged */
    TWI_ERR_TIMEOUT,   /* TWINT never came: bus held, or module hung */
    TWI_ERR_BUS        /* arbitration lost, bus error, unexpected status */
} twi_status_t;

void twi_init(void);

/* Write n bytes (the first is the register address) to 7-bit addr. */
twi_status_t twi_write(uint8_t addr, const uint8_t *data, uint8_t n);

/* Write one register. */
twi_status_t twi_write_reg(uint8_t addr, uint8_t reg, uint8_t value);

/* Read n >= 1 consecutive registers from reg (repeated START). */
twi_status_t twi_read(uint8_t addr, uint8_t reg, uint8_t *buf, uint8_t n);

/* Bus clear (NXP UM10204 rev. 7 §3.1.16): take the pins from the TWI
 * module, clock SCL up to nine times until the slave releases SDA, send a
 * STOP, then re-enable the module. Returns 1 when SDA is high afterwards. */
uint8_t twi_bus_clear(void);

#endif
