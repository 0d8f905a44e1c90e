#include "twi.h"

#include <avr/io.h>
#include <util/delay.h>
#include <util/twi.h>

#include "board.h"
#include "clock_pwm.h"

void twi_init(void)
{
    /* Internal pull-ups as a backstop; the MPU-6050 breakouts carry 4.7 k. */
    DDRC &= (uint8_t)~(_BV(BOARD_SDA_BIT) | _BV(BOARD_SCL_BIT));
    PORTC |= _BV(BOARD_SDA_BIT) | _BV(BOARD_SCL_BIT);
    TWSR = 0;                                         /* prescaler 1 */
    /* SCL = F_CPU / (16 + 2 TWBR): TWBR 12 -> 400 kHz (datasheet §22.5.2). */
    TWBR = (uint8_t)((F_CPU / TWI_SCL_HZ - 16UL) / 2UL);
    TWCR = _BV(TWEN);
}

/* Start a bus step and wait for TWINT; returns the status code or 0 on timeout. */
static uint8_t step(uint8_t twcr)
{
    TWCR = twcr;
    uint32_t t0 = clock_micros();
    while (!(TWCR & _BV(TWINT))) {
        if ((uint32_t)(clock_micros() - t0) > TWI_STEP_TIMEOUT_US)
            return 0;
    }
    return TW_STATUS;
}

static twi_status_t finish(twi_status_t st)
{
    if (st == TWI_ERR_TIMEOUT) {
        /* A hung module does not answer TWSTO: reset it by disabling it. */
        TWCR = 0;
        TWCR = _BV(TWEN);
    } else {
        TWCR = _BV(TWINT) | _BV(TWEN) | _BV(TWSTO);
    }
    return st;
}

static twi_status_t start(uint8_t sla)
{
    uint8_t s = step(_BV(TWINT) | _BV(TWSTA) | _BV(TWEN));
    if (s == 0)
        return TWI_ERR_TIMEOUT;
    if (s != TW_START && s != TW_REP_START)
        return TWI_ERR_BUS;
    TWDR = sla;
    s = step(_BV(TWINT) | _BV(TWEN));
    if (s == 0)
        return TWI_ERR_TIMEOUT;
    if (s == TW_MT_SLA_ACK || s == TW_MR_SLA_ACK)
        return TWI_OK;
    if (s == TW_MT_SLA_NACK || s == TW_MR_SLA_NACK)
        return TWI_ERR_NACK;
    return TWI_ERR_BUS;
}

static twi_status_t send_bytes(const uint8_t *data, uint8_t n)
{
    for (uint8_t i = 0; i < n; i++) {
        TWDR = data[i];
        uint8_t s = step(_BV(TWINT) | _BV(TWEN));
        if (s == 0)
            return TWI_ERR_TIMEOUT;
        if (s != TW_MT_DATA_ACK)
            return s == TW_MT_DATA_NACK ? TWI_ERR_NACK : TWI_ERR_BUS;
    }
    return TWI_OK;
}

twi_status_t twi_write(uint8_t addr, const uint8_t *data, uint8_t n)
{
    twi_status_t st = start((uint8_t)(addr << 1) | TW_WRITE);
    if (st == TWI_OK)
        st = send_bytes(data, n);
    return finish(st);
}

twi_status_t twi_write_reg(uint8_t addr, uint8_t reg, uint8_t value)
{
    uint8_t d[2] = {reg, value};
    return twi_write(addr, d, 2);
}

twi_status_t twi_read(uint8_t addr, uint8_t reg, uint8_t *buf, uint8_t n)
{
    twi_status_t st = start((uint8_t)(addr << 1) | TW_WRITE);
    if (st == TWI_OK)
        st = send_bytes(&reg, 1);
    if (st == TWI_OK)
        st = start((uint8_t)(addr << 1) | TW_READ);   /* repeated START */
    for (uint8_t i = 0; st == TWI_OK && i < n; i++) {
        uint8_t last = (uint8_t)(i + 1u == n);
        /* ACK every byte but the last, which is NACKed to end the read. */
        uint8_t s = step(last ? (_BV(TWINT) | _BV(TWEN))
                              : (_BV(TWINT) | _BV(TWEN) | _BV(TWEA)));
        if (s == 0)
            st = TWI_ERR_TIMEOUT;
        else if (s != (last ? TW_MR_DATA_NACK : TW_MR_DATA_ACK))
            st = TWI_ERR_BUS;
        else
            buf[i] = TWDR;
    }
    return finish(st);
}

/* Open-drain emulation on the port pins: low = output driving 0,
 * released = input with pull-up. */
#define LINE_LOW(bit)     do { PORTC &= (uint8_t)~_BV(bit); DDRC |= _BV(bit); } while (0)
#define LINE_RELEASE(bit) do { DDRC &= (uint8_t)~_BV(bit); PORTC |= _BV(bit); } while (0)
#define SDA_HIGH()        (PINC & _BV(BOARD_SDA_BIT))
#define HALF_BIT_US 5     /* 100 kHz clocking, slow enough for any slave */

uint8_t twi_bus_clear(void)
{
    TWCR = 0;                                         /* hand the pins back to the port */
    LINE_RELEASE(BOARD_SDA_BIT);
    LINE_RELEASE(BOARD_SCL_BIT);
    _delay_us(HALF_BIT_US);
    /* A slave stuck mid-byte releases SDA within nine clocks. */
    for (uint8_t i = 0; i < 9 && !SDA_HIGH(); i++) {
        LINE_LOW(BOARD_SCL_BIT);
        _delay_us(HALF_BIT_US);
        LINE_RELEASE(BOARD_SCL_BIT);
        _delay_us(HALF_BIT_US);
    }
    /* STOP: SDA rises while SCL is high. */
    LINE_LOW(BOARD_SCL_BIT);
    _delay_us(HALF_BIT_US);
    LINE_LOW(BOARD_SDA_BIT);
    _delay_us(HALF_BIT_US);
    LINE_RELEASE(BOARD_SCL_BIT);
    _delay_us(HALF_BIT_US);
    LINE_RELEASE(BOARD_SDA_BIT);
    _delay_us(HALF_BIT_US);
    uint8_t ok = SDA_HIGH() ? 1u : 0u;
    twi_init();
    return ok;
}
