#include "clock_pwm.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"

static volatile uint32_t base_us;   /* µs at the start of the current PWM period */
static volatile uint32_t base_ms;

void clock_pwm_init(void)
{
    PORTB &= (uint8_t)~(_BV(BOARD_SERVO0_BIT) | _BV(BOARD_SERVO1_BIT));
    DDRB |= _BV(BOARD_SERVO0_BIT) | _BV(BOARD_SERVO1_BIT);
    ICR1 = PWM_TOP;
    OCR1A = 0;
    OCR1B = 0;
    TCNT1 = 0;
    TCCR1A = _BV(WGM11);                              /* mode 14: WGM13:0 = 1110 */
    TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS11);     /* clk/8 */
    TIMSK1 = _BV(TOIE1);
}

ISR(TIMER1_OVF_vect)
{
    base_us += PWM_PERIOD_US;
    base_ms += PWM_PERIOD_US / 1000u;
}

/* Read the period base and counter consistently. TOV1 is set at TOP and
 * serviced after the counter restarts, so a pending flag with a small count
 * means one period has not been added yet. */
static uint16_t snapshot(uint32_t *us, uint32_t *ms)
{
    uint8_t sreg = SREG;
    cli();
    uint32_t b_us = base_us, b_ms = base_ms;
    uint16_t t = TCNT1;
    if ((TIFR1 & _BV(TOV1)) && t < (PWM_TOP / 2u)) {
        b_us += PWM_PERIOD_US;
        b_ms += PWM_PERIOD_US / 1000u;
    }
    SREG = sreg;
    *us = b_us;
    *ms = b_ms;
    return t;
}

uint32_t clock_micros(void)
{
    uint32_t us, ms;
    uint16_t t = snapshot(&us, &ms);
    return us + (t >> 1);
}

uint32_t clock_millis(void)
{
    uint32_t us, ms;
    uint16_t t = snapshot(&us, &ms);
    return ms + t / (1000u * PWM_TICKS_PER_US);
}

void servo_output(uint8_t ch, uint16_t pulse_us)
{
    /* Non-inverting fast PWM: high from BOTTOM through OCR1x, so the pulse
     * is OCR1x + 1 ticks. OCR1x is double-buffered and takes effect at the
     * next period, so a pulse is never cut short. */
    uint16_t ocr = pulse_us ? (uint16_t)(pulse_us * PWM_TICKS_PER_US - 1u) : 0u;
    uint8_t com = ch == 0 ? _BV(COM1A1) : _BV(COM1B1);
    uint8_t sreg = SREG;
    cli();
    if (ch == 0)
        OCR1A = ocr;
    else
        OCR1B = ocr;
    if (pulse_us)
        TCCR1A |= com;
    else
        TCCR1A &= (uint8_t)~com;                      /* port drives the pin low */
    SREG = sreg;
}
