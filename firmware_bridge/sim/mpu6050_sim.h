/* A simulated MPU-6050 on simavr's TWI bus: the register file the firmware
 * uses, data-ready pulses on INT at the programmed rate, readings from a
 * motion_t truth converted to counts at the programmed full scale, and
 * injectable bus faults. */
#ifndef SIM_MPU6050_SIM_H
#define SIM_MPU6050_SIM_H

#include <stdint.h>

#include "motion.h"
#include "sim_avr.h"
#include "sim_irq.h"

typedef struct {
    avr_t *avr;
    motion_t *motion;
    uint8_t addr;                 /* 7-bit */
    uint8_t regs[128];
    uint8_t pending[14];          /* a sample that arrived during a read */
    uint8_t have_pending;
    uint8_t ptr;                  /* register pointer, auto-incrementing */
    uint8_t selected;             /* addressed since the last START/STOP */
    uint8_t reading;              /* addressed for read */
    uint8_t expect_reg;           /* next written byte is the register pointer */
    uint8_t int_level;
    uint32_t status_seq;          /* TWI status changes seen (harness TWINT fix) */
    uint8_t sla_w_phase;          /* an SLA+W is on the bus (simavr 1.6 status fix) */
    /* faults */
    uint64_t nack_until;          /* cycle; address NACKed before it */
    uint8_t sda_stuck;            /* holding SDA low until enough SCL clocks */
    uint16_t stuck_clocks_needed, stuck_clocks_seen;
    uint8_t scl_level;
    uint64_t scl_hold_until;      /* cycle; the slave stretches SCL (holds it low) before */
    /* noise, counts (1 sigma), deterministic */
    double gyr_noise_rad_s, acc_noise_m_s2;
    uint64_t rng;
    /* statistics */
    uint32_t samples, reads, nacked, resets;
    /* data-ready to read: from each INT rising edge to the master selecting
     * the data registers (register pointer 0x3B: the start of the burst read),
     * cycles; a sample whose read never started before the next one is unread */
    uint64_t drdy_cycle;          /* rising edge of the newest data-ready */
    uint8_t drdy_unread;          /* it has not been read yet */
    uint32_t unread;
    uint64_t latency_max, latency_sum, latency_n;
    int trace;                    /* print bus messages on stderr */
    /* wiring */
    avr_irq_t *twi_in;            /* slave -> TWI module */
    avr_irq_t *int_pin;           /* PD2 */
    avr_irq_t *sda_pin;           /* PC4 */
    void (*event)(const char *what, void *ctx);  /* fault start/end reporting */
    void *event_ctx;
} mpu6050_sim_t;

/* Attach to avr's TWI module, PD2 (INT) and PC4/PC5 (SDA/SCL). */
void mpu6050_sim_attach(mpu6050_sim_t *s, avr_t *avr, motion_t *motion, uint8_t addr);

/* Hold SCL low (a slave clock-stretching forever) for duration_us: the TWI
 * module never completes a step, so the master's timeouts must fire. */
void mpu6050_sim_fault_hang(mpu6050_sim_t *s, uint32_t duration_us);

/* 1 while SCL is held low by a hang fault (the harness then keeps TWINT clear). */
int mpu6050_sim_scl_held(mpu6050_sim_t *s);

/* Re-attach after simavr reset the MCU (a watchdog reset drops cycle timers). */
void mpu6050_sim_mcu_reset(mpu6050_sim_t *s);

/* NACK every address for duration_us from now (sensor keeps sampling). */
void mpu6050_sim_fault_nack(mpu6050_sim_t *s, uint32_t duration_us);

/* Hold SDA low (as a slave stuck mid-byte does) and NACK until the master
 * has clocked SCL clocks times with the TWI module off (bus clear). */
void mpu6050_sim_fault_stuck(mpu6050_sim_t *s, uint16_t clocks);

#endif
