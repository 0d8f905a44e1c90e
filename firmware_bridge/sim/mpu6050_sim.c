/* Register facts: InvenSense RM-MPU-6000A-00 rev. 4.2 (register map) and
 * PS-MPU-6000A-00 rev. 3.4 (product specification). */
#include "mpu6050_sim.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "avr_ioport.h"
#include "avr_twi.h"
#include "sim_cycle_timers.h"
#include "sim_time.h"

#define REG_SMPLRT_DIV   0x19
#define REG_CONFIG       0x1A
#define REG_GYRO_CONFIG  0x1B
#define REG_ACCEL_CONFIG 0x1C
#define REG_INT_ENABLE   0x38
#define REG_INT_STATUS   0x3A
#define REG_DATA         0x3B
#define REG_PWR_MGMT_1   0x6B
#define REG_WHO_AM_I     0x75

#define RAD_TO_DEG (180.0 / 3.14159265358979323846)
#define STANDARD_GRAVITY 9.80665
#define INT_PULSE_US 50        /* INT_PIN_CFG LATCH_INT_EN = 0: 50 µs pulse (RM §4.15) */
#define TEMP_C 25.0            /* die temperature reported */

static void emit(mpu6050_sim_t *s, const char *what)
{
    if (s->event)
        s->event(what, s->event_ctx);
}

static void power_on_reset(mpu6050_sim_t *s)
{
    memset(s->regs, 0, sizeof s->regs);
    s->regs[REG_PWR_MGMT_1] = 0x40;          /* wakes up asleep (RM §4.28) */
    s->regs[REG_WHO_AM_I] = 0x68;
    s->have_pending = 0;
}

static double gaussian(mpu6050_sim_t *s)
{
    /* xorshift64 + Box-Muller: reproducible noise for a given seed. */
    double u[2];
    for (int i = 0; i < 2; i++) {
        s->rng ^= s->rng << 13;
        s->rng ^= s->rng >> 7;
        s->rng ^= s->rng << 17;
        u[i] = ((double)(s->rng >> 11) + 0.5) / 9007199254740992.0;
    }
    return sqrt(-2.0 * log(u[0])) * cos(2.0 * 3.14159265358979323846 * u[1]);
}

static int16_t counts(double v)
{
    double r = floor(v + 0.5);
    if (r > 32767.0)
        return 32767;                        /* the sensor saturates */
    if (r < -32768.0)
        return -32768;
    return (int16_t)r;
}

static void take_sample(mpu6050_sim_t *s, uint8_t out[14])
{
    static const double gyr_lsb_per_dps[4] = {131.0, 65.5, 32.8, 16.4};
    double t = (double)s->avr->cycle / (double)s->avr->frequency;
    double gyr[3], acc[3];
    motion_at(s->motion, t, gyr, acc);
    double g_scale = gyr_lsb_per_dps[(s->regs[REG_GYRO_CONFIG] >> 3) & 3] * RAD_TO_DEG;
    double a_scale = (double)(16384 >> ((s->regs[REG_ACCEL_CONFIG] >> 3) & 3)) / STANDARD_GRAVITY;
    int16_t v[7];
    for (int i = 0; i < 3; i++) {
        double a = acc[i], g = gyr[i];
        if (s->acc_noise_m_s2 > 0)
            a += s->acc_noise_m_s2 * gaussian(s);
        if (s->gyr_noise_rad_s > 0)
            g += s->gyr_noise_rad_s * gaussian(s);
        v[i] = counts(a * a_scale);
        v[4 + i] = counts(g * g_scale);
    }
    v[3] = counts((TEMP_C - 36.53) * 340.0); /* temp = raw / 340 + 36.53 °C (RM §4.18) */
    for (int i = 0; i < 7; i++) {            /* big-endian, high byte first */
        out[2 * i] = (uint8_t)((uint16_t)v[i] >> 8);
        out[2 * i + 1] = (uint8_t)v[i];
    }
}

static avr_cycle_count_t int_end(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    mpu6050_sim_t *s = param;
    s->int_level = 0;
    avr_raise_irq(s->int_pin, 0);
    return 0;
}

static avr_cycle_count_t sample_period(mpu6050_sim_t *s)
{
    /* Gyro output rate 8 kHz with the DLPF off (DLPF_CFG 0 or 7), else
     * 1 kHz; sample rate = that / (1 + SMPLRT_DIV) (RM §4.2). */
    uint8_t dlpf = s->regs[REG_CONFIG] & 7;
    uint32_t base = (dlpf == 0 || dlpf == 7) ? 8000u : 1000u;
    return (avr_cycle_count_t)s->avr->frequency / base * (1u + s->regs[REG_SMPLRT_DIV]);
}

static avr_cycle_count_t sample_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    mpu6050_sim_t *s = param;
    if (s->regs[REG_PWR_MGMT_1] & 0x40)      /* asleep: look again in 1 ms */
        return when + s->avr->frequency / 1000u;
    uint8_t data[14];
    take_sample(s, data);
    s->samples++;
    if (s->selected && s->reading) {         /* keep a burst read consistent */
        memcpy(s->pending, data, sizeof data);
        s->have_pending = 1;
    } else {
        memcpy(&s->regs[REG_DATA], data, sizeof data);
    }
    s->regs[REG_INT_STATUS] |= 0x01;         /* DATA_RDY_INT */
    if (s->regs[REG_INT_ENABLE] & 0x01) {
        if (s->drdy_unread)
            s->unread++;
        s->drdy_unread = 1;
        s->drdy_cycle = s->avr->cycle;
        s->int_level = 1;
        avr_raise_irq(s->int_pin, 1);
        avr_cycle_timer_register_usec(s->avr, INT_PULSE_US, int_end, s);
    }
    return when + sample_period(s);
}

static void write_reg(mpu6050_sim_t *s, uint8_t reg, uint8_t v)
{
    if (reg == REG_PWR_MGMT_1 && (v & 0x80)) {  /* DEVICE_RESET */
        power_on_reset(s);
        s->resets++;
        emit(s, "sensor-reset");
        return;
    }
    if (reg == REG_WHO_AM_I || (reg >= REG_DATA && reg < REG_DATA + 14) || reg == REG_INT_STATUS)
        return;                              /* read-only */
    s->regs[reg] = v;
}

static uint8_t read_reg(mpu6050_sim_t *s, uint8_t reg)
{
    uint8_t v = s->regs[reg];
    if (reg == REG_INT_STATUS)
        s->regs[REG_INT_STATUS] = 0;         /* cleared by reading (RM §4.16) */
    return v;
}

static void ack(mpu6050_sim_t *s)
{
    avr_raise_irq(s->twi_in, avr_twi_irq_msg(TWI_COND_ACK, s->addr, 1));
}

static void twi_output(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    mpu6050_sim_t *s = param;
    avr_twi_msg_irq_t m;
    m.u.v = value;
    uint8_t msg = m.u.twi.msg;
    if (s->trace)                            /* MPU_SIM_TRACE=1: every bus message */
        fprintf(stderr, "twi %llu msg %02x addr %02x data %02x\n",
                (unsigned long long)s->avr->cycle, msg, m.u.twi.addr, m.u.twi.data);

    if (msg & TWI_COND_STOP) {
        s->selected = 0;
        s->reading = 0;
        if (s->have_pending) {
            memcpy(&s->regs[REG_DATA], s->pending, 14);
            s->have_pending = 0;
        }
    }
    if (msg & TWI_COND_START) {
        s->selected = 0;
        s->sla_w_phase = !(m.u.twi.addr & 1);
        if ((m.u.twi.addr >> 1) != s->addr)
            return;
        if (s->sda_stuck || s->avr->cycle < s->nack_until || mpu6050_sim_scl_held(s)) {
            s->nacked++;                     /* no ACK: the master sees SLA NACK */
            return;
        }
        s->selected = 1;
        s->reading = m.u.twi.addr & 1;
        s->expect_reg = !s->reading;
        ack(s);
        return;
    }
    if (!s->selected)
        return;
    if (msg & TWI_COND_WRITE) {
        if (s->expect_reg) {
            s->ptr = m.u.twi.data & 0x7F;
            s->expect_reg = 0;
            if (s->ptr == REG_DATA && s->drdy_unread) {  /* a sample read begins */
                uint64_t c = s->avr->cycle - s->drdy_cycle;
                s->drdy_unread = 0;
                if (c > s->latency_max)
                    s->latency_max = c;
                s->latency_sum += c;
                s->latency_n++;
            }
        } else {
            write_reg(s, s->ptr, m.u.twi.data);
            s->ptr = (s->ptr + 1) & 0x7F;
        }
        ack(s);
    } else if (msg & TWI_COND_READ) {
        uint8_t v = read_reg(s, s->ptr);
        s->ptr = (s->ptr + 1) & 0x7F;
        s->reads++;
        avr_raise_irq(s->twi_in, avr_twi_irq_msg(TWI_COND_READ, s->addr, v));
    }
}

static void drive_bus(mpu6050_sim_t *s);

/* SCL level from the port: the TWI module is off during a bus clear, and
 * the firmware drives the line open-drain style (DDR 1 + PORT 0 = low). */
static void port_c_changed(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    mpu6050_sim_t *s = param;
    avr_ioport_state_t st;
    if (avr_ioctl(s->avr, AVR_IOCTL_IOPORT_GETSTATE('C'), &st) != 0)
        return;
    uint8_t scl = !(((st.ddr >> 5) & 1) && !((st.port >> 5) & 1));
    if (s->scl_level && !scl && s->sda_stuck) {
        if (++s->stuck_clocks_seen >= s->stuck_clocks_needed) {
            s->sda_stuck = 0;
            drive_bus(s);
            emit(s, "sda-released");
        }
    }
    s->scl_level = scl;
}

/* The bus wires as the port sees them when its pins are inputs: SCL pulled up by
 * the breakout's resistor, SDA pulled up unless the stuck slave holds it low. */
static void drive_bus(mpu6050_sim_t *s)
{
    unsigned long level = (s->sda_stuck ? 0u : 0x10u) | (mpu6050_sim_scl_held(s) ? 0u : 0x20u);
    avr_ioport_external_t ext = {.name = 'C', .mask = 0x30, .value = level};
    avr_ioctl(s->avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('C'), &ext);
    avr_raise_irq(s->sda_pin, s->sda_stuck ? 0 : 1);
}

#define TWSR_ADDR 0xB9                       /* ATmega328P TWSR in data space */

/* simavr 1.6 reports the SLA+W phase with the data-phase codes (0x28/0x30
 * instead of 0x18/0x20; fixed upstream later). Real hardware gives 0x18/0x20,
 * and the firmware is written for real hardware, so the harness corrects
 * the status register when the module sets it for an address phase. */
static void twi_status(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    mpu6050_sim_t *s = param;
    if (s->sla_w_phase && (value == 0x28 || value == 0x30)) {
        uint8_t fixed = value == 0x28 ? 0x18 : 0x20;
        s->avr->data[TWSR_ADDR] = (uint8_t)((s->avr->data[TWSR_ADDR] & 0x07) | fixed);
        value = fixed;
    }
    if (value != 0xF8)
        s->sla_w_phase = 0;
    s->status_seq++;
}

void mpu6050_sim_attach(mpu6050_sim_t *s, avr_t *avr, motion_t *motion, uint8_t addr)
{
    memset(s, 0, sizeof *s);
    s->avr = avr;
    s->motion = motion;
    s->addr = addr;
    s->scl_level = 1;
    s->rng = 0x9E3779B97F4A7C15ull;
    s->trace = getenv("MPU_SIM_TRACE") != NULL;
    power_on_reset(s);
    s->twi_in = avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT),
                            twi_output, s);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_STATUS),
                            twi_status, s);
    s->int_pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2);
    s->sda_pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), 4);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), IOPORT_IRQ_REG_PORT),
                            port_c_changed, s);
    avr_irq_register_notify(
        avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), IOPORT_IRQ_DIRECTION_ALL),
        port_c_changed, s);
    avr_raise_irq(s->int_pin, 0);
    drive_bus(s);                            /* bus idle: pulled up */
    avr_cycle_timer_register(avr, avr->frequency / 1000u, sample_tick, s);
}

int mpu6050_sim_scl_held(mpu6050_sim_t *s)
{
    return s->avr->cycle < s->scl_hold_until;
}

static avr_cycle_count_t hang_end(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    mpu6050_sim_t *s = param;
    drive_bus(s);
    emit(s, "scl-released");
    return 0;
}

void mpu6050_sim_fault_hang(mpu6050_sim_t *s, uint32_t duration_us)
{
    s->scl_hold_until = s->avr->cycle + avr_usec_to_cycles(s->avr, duration_us);
    drive_bus(s);
    avr_cycle_timer_register_usec(s->avr, duration_us, hang_end, s);
}

void mpu6050_sim_mcu_reset(mpu6050_sim_t *s)
{
    /* The sensor keeps its power and registers through an MCU reset (it is a
     * separate chip); only the wiring state and its sample clock are restored. */
    s->selected = 0;
    s->reading = 0;
    drive_bus(s);
    avr_raise_irq(s->int_pin, 0);
    avr_cycle_timer_register(s->avr, s->avr->frequency / 1000u, sample_tick, s);
}

void mpu6050_sim_fault_nack(mpu6050_sim_t *s, uint32_t duration_us)
{
    s->nack_until = s->avr->cycle + avr_usec_to_cycles(s->avr, duration_us);
}

void mpu6050_sim_fault_stuck(mpu6050_sim_t *s, uint16_t clocks)
{
    s->sda_stuck = 1;
    s->stuck_clocks_needed = clocks ? clocks : 1;
    s->stuck_clocks_seen = 0;
    drive_bus(s);
}
