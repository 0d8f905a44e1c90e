/* Timer1: two 50 Hz servo outputs with 0.5 µs resolution, and the
 * microsecond clock derived from the same counter.
 *
 * Fast PWM mode 14 (TOP = ICR1), prescaler 8: 16 MHz / 8 = 2 MHz ticks of
 * 0.5 µs, ICR1 = 39999 gives a 20.000 ms period (ATmega328P datasheet
 * §15.9.3). OC1A = PB1 [D9], OC1B = PB2 [D10]. */
#ifndef BRIDGE_CLOCK_PWM_H
#define BRIDGE_CLOCK_PWM_H

#include <stdint.h>

#define PWM_TOP          39999u
#define PWM_PERIOD_US    20000u
#define PWM_TICKS_PER_US 2u

void clock_pwm_init(void);

/* Microseconds since clock_pwm_init, wrapping at 2^32. Safe in ISRs. */
uint32_t clock_micros(void);

/* Milliseconds since clock_pwm_init (20 ms steps plus the counter). */
uint32_t clock_millis(void);

/* Set output ch (0 or 1) to pulse_us; 0 disconnects it and holds it low. */
void servo_output(uint8_t ch, uint16_t pulse_us);

#endif
