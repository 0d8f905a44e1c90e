/* simavr harness for the bridge firmware.
 *
 * Runs the real firmware ELF on simavr's ATmega328P at 16 MHz with
 *   - a simulated MPU-6050 on the TWI bus (mpu6050_sim.c) whose readings follow
 *     a motion file (--motion) or a live feed on stdin;
 *   - USART0 on a pseudo-terminal (path printed as "pty PATH"), raw, 8N1;
 *   - the servo pins PB1/PB2 observed: every pulse printed as
 *     "pwm CH RISE_US WIDTH_US" (widths from cycle stamps, 1/16 µs resolution);
 *   - fault injection (--fault, or stdin commands);
 *   - host frames fed into the UART at fixed simulated times (--host-frames),
 *     so a test of the device under commands depends on no host scheduling;
 *   - cycle accounting: worst-case and mean cycles of every interrupt handler
 *     (vector entry to RETI, plus the 4-cycle hardware response, datasheet
 *     §6.7), of the main loop's work per sample (from the INT0 handler's
 *     RETI to the next SLEEP, handler cycles excluded) and of each main-loop
 *     pass (from one WDR, the first instruction of a pass, to the next,
 *     handler cycles excluded; separately for the passes that handled a host
 *     frame, i.e. called command_handle), and the sensor's data-ready to
 *     read latency (mpu6050_sim.h), printed as "stats" lines at exit.
 *
 * Simulated time is paced to --speed times real time (default 1; 0 = as fast
 * as the host can), so a host on the pty sees a real-time device; when the
 * host machine cannot keep up, simulated time simply runs slower. The pty is
 * flow-controlled: while more than OUT_HIGH_WATER bytes wait for the host,
 * simulated time stops until it reads them, so a slow host (a loaded machine)
 * never loses bytes and the device never notices. A host that reads nothing for
 * STALL_LIMIT_S wall seconds is taken to be absent: the output is then dropped
 * (counted in pty_dropped, like an unread USB CDC port) until it reads again.
 *
 * stdin commands (one per line; EOF ends the run):
 *   motion GX GY GZ AX AY AZ   truth from now on (rad/s, m/s², sensor frame)
 *   fault nack MS              the sensor NACKs every address for MS ms
 *   fault stuck CLOCKS         the sensor holds SDA low until CLOCKS SCL clocks
 *   fault hang MS              the sensor holds SCL low (endless clock stretch) MS ms
 *   quit
 * stdout events: pty, ready, time, pwm, event, reset, stats (see README). */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_timer.h"
#include "avr_uart.h"
#include "mpu6050_sim.h"
#include "motion.h"
#include "sim_avr.h"
#include "sim_cycle_timers.h"
#include "sim_elf.h"
#include "sim_time.h"

#define F_CPU 16000000u
#define N_VECTORS 26                 /* ATmega328P vector table, 4 bytes each */
#define VEC_INT0 1
#define OP_RETI 0x9518
#define OP_SLEEP 0x9588
#define OP_WDR 0x95A8
#define ISR_RESPONSE_CYCLES 4        /* datasheet §6.7 */
#define POLL_US 250
#define OUT_HIGH_WATER 4096            /* bytes waiting for the host before time stops */
#define STALL_LIMIT_S 10.0             /* wall s without a byte read: nobody reads */
#define TWCR_ADDR 0xBC                /* ATmega328P TWCR in data space */
#define TCCR1A_ADDR 0x80
#define OCR1AL_ADDR 0x88              /* OCR1AL, OCR1AH, OCR1BL, OCR1BH */

static const char *vector_names[N_VECTORS] = {
    "RESET", "INT0", "INT1", "PCINT0", "PCINT1", "PCINT2", "WDT", "TIMER2_COMPA",
    "TIMER2_COMPB", "TIMER2_OVF", "TIMER1_CAPT", "TIMER1_COMPA", "TIMER1_COMPB",
    "TIMER1_OVF", "TIMER0_COMPA", "TIMER0_COMPB", "TIMER0_OVF", "SPI_STC", "USART_RX",
    "USART_UDRE", "USART_TX", "ADC", "EE_READY", "ANALOG_COMP", "TWI", "SPM_READY"};

typedef struct {
    uint64_t at_us;
    int kind;                        /* 0 nack, 1 stuck, 2 hang */
    uint32_t arg;
} scheduled_fault_t;

static struct {
    avr_t *avr;
    motion_t motion;
    mpu6050_sim_t mpu;
    int pty_master, pty_slave;
    char pty_name[128];
    avr_irq_t *uart_in;
    int xoff;
    uint8_t out[1 << 16];
    size_t out_len;
    uint64_t out_dropped;
    uint8_t in[4096];
    size_t in_len, in_pos;
    int pty_mid_frame;               /* the last pty byte fed was not a delimiter */
    /* --host-frames: one frame every period, cycling through the list */
    uint8_t inj[8][64];
    size_t inj_frame_len[8];
    int n_inj, inj_next;
    uint64_t inj_period_us, inj_start_us;
    const uint8_t *inj_cur;
    size_t inj_len, inj_pos;
    uint64_t inj_sent;
    char ctl[4096];
    size_t ctl_len;
    int stdin_open;
    double speed;
    double duration_s;
    struct timespec wall0;
    uint64_t next_time_report_us;
    volatile sig_atomic_t quit;
    /* PWM */
    int level[2];
    uint64_t rise[2];
    /* cycle accounting */
    int in_isr, isr_vec;
    uint64_t isr_start, isr_cycles_total;
    uint64_t isr_max[N_VECTORS], isr_sum[N_VECTORS], isr_n[N_VECTORS];
    int after_int0;
    uint64_t span_start, span_isr_base;
    uint64_t loop_max, loop_sum, loop_n;
    int pass_open, pass_cmd;
    uint32_t pass_pc;
    uint64_t pass_start, pass_isr_base;
    uint64_t pass_max, pass_sum, pass_n, pass_cmd_max, pass_cmd_sum, pass_cmd_n;
    uint32_t command_pc;              /* command_handle's entry, 0 if not in the ELF */
    int host_absent;                  /* no byte read for STALL_LIMIT_S: drop output */
    uint64_t resets;
    scheduled_fault_t faults[16];
    int n_faults;
    avr_timer_t *timer1;
} H;

static void say(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfprintf(stdout, fmt, ap);
    va_end(ap);
    fputc('\n', stdout);
    fflush(stdout);
}

static uint64_t now_us(void)
{
    return H.avr->cycle / (F_CPU / 1000000u);
}

static void mpu_event(const char *what, void *ctx)
{
    (void)ctx;
    say("event %s %llu", what, (unsigned long long)now_us());
}

/* --- UART <-> pty ------------------------------------------------------- */

static void uart_out(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (H.out_len < sizeof H.out && !H.host_absent)
        H.out[H.out_len++] = (uint8_t)value;
    else
        H.out_dropped++;             /* nobody reads the pty: like an unread USB CDC */
}

/* Into the UART's receive FIFO (simavr paces it at the line rate and raises XOFF
 * when full). An injected frame and a pty frame never interleave: each stream
 * waits while the other is in the middle of a frame. */
static void feed_uart(void)
{
    while (!H.xoff) {
        if (H.inj_pos < H.inj_len && !H.pty_mid_frame) {
            avr_raise_irq(H.uart_in, H.inj_cur[H.inj_pos++]);
        } else if (H.in_pos < H.in_len && H.inj_pos >= H.inj_len) {
            uint8_t b = H.in[H.in_pos++];
            H.pty_mid_frame = b != 0;
            avr_raise_irq(H.uart_in, b);
        } else {
            break;
        }
    }
}

static avr_cycle_count_t inject_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    if (H.inj_pos >= H.inj_len) {    /* else the previous one is still going in: skip */
        H.inj_cur = H.inj[H.inj_next];
        H.inj_len = H.inj_frame_len[H.inj_next];
        H.inj_pos = 0;
        H.inj_next = (H.inj_next + 1) % H.n_inj;
        H.inj_sent++;
        feed_uart();
    }
    return when + avr_usec_to_cycles(avr, H.inj_period_us);
}

static void inject_schedule(void)
{
    if (!H.n_inj)
        return;
    uint64_t t = now_us();
    uint64_t k = t <= H.inj_start_us ? 0 : (t - H.inj_start_us + H.inj_period_us - 1) / H.inj_period_us;
    uint64_t at = H.inj_start_us + k * H.inj_period_us;
    avr_cycle_timer_register(H.avr, avr_usec_to_cycles(H.avr, at - t) + 1, inject_tick, NULL);
}

/* "PERIOD_US:START_US:HEX[,HEX...]" (wire bytes, delimiter included). */
static int parse_host_frames(const char *arg)
{
    unsigned long long period, start;
    int used = 0;
    if (sscanf(arg, "%llu:%llu:%n", &period, &start, &used) != 2 || period == 0)
        return -1;
    H.inj_period_us = period;
    H.inj_start_us = start;
    const char *p = arg + used;
    while (*p && H.n_inj < 8) {
        size_t n = 0;
        while (*p && *p != ',') {
            unsigned byte;
            if (n >= sizeof H.inj[0] || sscanf(p, "%2x", &byte) != 1 || !p[1] || p[1] == ',')
                return -1;
            H.inj[H.n_inj][n++] = (uint8_t)byte;
            p += 2;
        }
        if (n == 0)
            return -1;
        H.inj_frame_len[H.n_inj++] = n;
        if (*p == ',')
            p++;
    }
    return *p || H.n_inj == 0 ? -1 : 0;
}

static void uart_xon(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    (void)param;
    H.xoff = 0;
    feed_uart();
}

static void uart_xoff(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    (void)param;
    H.xoff = 1;
}

static void pump_pty(void)
{
    if (H.host_absent) {
        struct pollfd pfd = {.fd = H.pty_master, .events = POLLOUT};
        if (poll(&pfd, 1, 0) == 1 && (pfd.revents & POLLOUT))
            H.host_absent = 0;       /* someone reads the pty again */
    }
    if (H.out_len) {
        ssize_t w = write(H.pty_master, H.out, H.out_len);
        if (w > 0) {
            memmove(H.out, H.out + w, H.out_len - (size_t)w);
            H.out_len -= (size_t)w;
            H.host_absent = 0;
        }
    }
    if (H.in_pos >= H.in_len) {
        H.in_pos = H.in_len = 0;
        ssize_t r = read(H.pty_master, H.in, sizeof H.in);
        if (r > 0)
            H.in_len = (size_t)r;
    }
    feed_uart();
}

/* --- PWM observation ---------------------------------------------------- */

static void servo_pin(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    int ch = (int)(intptr_t)param;
    int level = value != 0;
    if (level == H.level[ch])
        return;
    H.level[ch] = level;
    if (level) {
        H.rise[ch] = H.avr->cycle;
    } else if (H.rise[ch]) {
        double width_us = (double)(H.avr->cycle - H.rise[ch]) / (F_CPU / 1e6);
        say("pwm %d %llu %.4f", ch, (unsigned long long)(H.rise[ch] / (F_CPU / 1000000u)),
            width_us);
    }
}

/* --- control channel and faults ----------------------------------------- */

static void inject(int kind, uint32_t arg)
{
    if (kind == 0) {
        mpu6050_sim_fault_nack(&H.mpu, arg * 1000u);
        say("event fault-nack %llu %u", (unsigned long long)now_us(), arg);
    } else if (kind == 2) {
        mpu6050_sim_fault_hang(&H.mpu, arg * 1000u);
        say("event fault-hang %llu %u", (unsigned long long)now_us(), arg);
    } else {
        mpu6050_sim_fault_stuck(&H.mpu, (uint16_t)arg);
        say("event fault-stuck %llu %u", (unsigned long long)now_us(), arg);
    }
}

static void control_line(char *line)
{
    double v[6];
    unsigned arg;
    if (sscanf(line, "motion %lf %lf %lf %lf %lf %lf", &v[0], &v[1], &v[2], &v[3], &v[4],
               &v[5]) == 6) {
        motion_set_live(&H.motion, v, v + 3);
    } else if (sscanf(line, "fault nack %u", &arg) == 1) {
        inject(0, arg);
    } else if (sscanf(line, "fault stuck %u", &arg) == 1) {
        inject(1, arg);
    } else if (sscanf(line, "fault hang %u", &arg) == 1) {
        inject(2, arg);
    } else if (strncmp(line, "quit", 4) == 0) {
        H.quit = 1;
    } else if (line[0]) {
        say("error unknown control command: %s", line);
    }
}

static void poll_control(void)
{
    if (!H.stdin_open)
        return;
    ssize_t r = read(STDIN_FILENO, H.ctl + H.ctl_len, sizeof H.ctl - 1 - H.ctl_len);
    if (r == 0) {
        H.stdin_open = 0;            /* the controlling process went away */
        H.quit = 1;
        return;
    }
    if (r < 0)
        return;
    H.ctl_len += (size_t)r;
    H.ctl[H.ctl_len] = 0;
    char *nl;
    while ((nl = strchr(H.ctl, '\n'))) {
        *nl = 0;
        control_line(H.ctl);
        size_t used = (size_t)(nl + 1 - H.ctl);
        memmove(H.ctl, nl + 1, H.ctl_len - used + 1);
        H.ctl_len -= used;
    }
    if (H.ctl_len == sizeof H.ctl - 1)
        H.ctl_len = 0;               /* an over-long line: drop it */
}

/* --- the periodic poll: I/O, pacing, scheduled faults -------------------- */

static double wall_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)(t.tv_sec - H.wall0.tv_sec) + 1e-9 * (double)(t.tv_nsec - H.wall0.tv_nsec);
}

/* Flow control towards the host: while the host has OUT_HIGH_WATER bytes or more
 * to read, simulated time waits (the device sees nothing of it), until the host
 * reads, quits, or has read nothing for STALL_LIMIT_S. */
static void wait_for_host(void)
{
    if (H.out_len < OUT_HIGH_WATER || H.host_absent)
        return;
    double since = wall_s();
    while (H.out_len >= OUT_HIGH_WATER && !H.quit) {
        struct pollfd pfd = {.fd = H.pty_master, .events = POLLOUT};
        poll(&pfd, 1, 20);
        size_t before = H.out_len;
        pump_pty();
        poll_control();
        if (H.out_len < before) {
            since = wall_s();
        } else if (wall_s() - since > STALL_LIMIT_S) {
            H.host_absent = 1;       /* until the host reads again (pump_pty) */
            H.out_dropped += H.out_len;
            H.out_len = 0;
        }
    }
}

static avr_cycle_count_t poll_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    pump_pty();
    poll_control();
    wait_for_host();
    uint64_t t_us = now_us();
    for (int i = 0; i < H.n_faults; i++) {
        if (H.faults[i].at_us && t_us >= H.faults[i].at_us) {
            inject(H.faults[i].kind, H.faults[i].arg);
            H.faults[i].at_us = 0;
        }
    }
    if (t_us >= H.next_time_report_us) {
        say("time %llu %.3f", (unsigned long long)t_us, wall_s());
        H.next_time_report_us += 100000u;
    }
    if (H.duration_s > 0 && (double)t_us * 1e-6 >= H.duration_s)
        H.quit = 1;
    if (H.speed > 0) {
        double ahead = (double)t_us * 1e-6 / H.speed - wall_s();
        if (ahead > 0.001) {
            struct timespec d = {0, (long)(ahead * 1e9)};
            nanosleep(&d, NULL);
        }
    }
    return when + avr_usec_to_cycles(avr, POLL_US);
}

static void no_sleep(avr_t *avr, avr_cycle_count_t howlong)
{
    /* simavr's default usleep()s through every SLEEP; poll_tick paces instead. */
    (void)avr;
    (void)howlong;
}

static void uart_quiet(void)
{
    uint32_t flags = 0;
    avr_ioctl(H.avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(H.avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
}

static void after_reset(void)
{
    uart_quiet();
    H.xoff = 0;
    avr_cycle_timer_register_usec(H.avr, POLL_US, poll_tick, NULL);
    H.inj_len = H.inj_pos = 0;
    inject_schedule();
    mpu6050_sim_mcu_reset(&H.mpu);
}

static void on_signal(int sig)
{
    (void)sig;
    H.quit = 1;
}

/* --- Timer1 output compare ------------------------------------------------ */

/* simavr 1.6 recomputes a compare unit's match time only when the timer is
 * reconfigured (mode or clock writes), not when OCR1x is written in fast PWM
 * mode, so a running PWM would never change width. On the chip OCR1x is
 * double-buffered and takes effect at BOTTOM, with the output high for
 * OCR1x + 1 timer ticks (datasheet §15.9.3). The harness applies the new
 * value to the compare unit, which simavr schedules from the next overflow:
 * the same "next period" semantics. */
static void timer1_find(void)
{
    for (avr_io_t *io = H.avr->io_port; io; io = io->next)
        if (io->kind && strcmp(io->kind, "timer") == 0 && ((avr_timer_t *)io)->name == '1')
            H.timer1 = (avr_timer_t *)io;
}

static void timer1_written(uint16_t addr)
{
    if (!H.timer1)
        return;
    if (addr >= OCR1AL_ADDR && addr <= OCR1AL_ADDR + 3) {
        int ch = (addr - OCR1AL_ADDR) / 2;
        uint16_t ocr = (uint16_t)(H.avr->data[OCR1AL_ADDR + 2 * ch] |
                                  (H.avr->data[OCR1AL_ADDR + 2 * ch + 1] << 8));
        uint16_t top = (uint16_t)(H.avr->data[0x86] | (H.avr->data[0x87] << 8)); /* ICR1 */
        H.timer1->comp[ch].comp_cycles =
            (ocr && ocr <= top) ? (uint64_t)H.timer1->cs_div_value * (ocr + 1u) : 0;
    } else if (addr == TCCR1A_ADDR) {
        /* COM1x1:0 = 0 hands the pin back to PORTB, which the firmware keeps low. */
        uint8_t tccr = H.avr->data[TCCR1A_ADDR];
        avr_irq_t *pb = avr_io_getirq(H.avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 0);
        if (!(tccr & 0xC0) && H.level[0])
            avr_raise_irq(pb + 1, 0);
        if (!(tccr & 0x30) && H.level[1])
            avr_raise_irq(pb + 2, 0);
    }
}

/* --- cycle accounting per executed instruction --------------------------- */

/* Main-loop passes: from the loop's WDR (its first instruction) to the next
 * WDR at the same address or to a SLEEP, whichever comes first, so idle time
 * is not counted (the watchdog calls at start-up are elsewhere: no pass). */
static void pass_end(void)
{
    if (!H.pass_open)
        return;
    uint64_t c = H.avr->cycle - H.pass_start - (H.isr_cycles_total - H.pass_isr_base);
    H.pass_open = 0;
    if (c > H.pass_max)
        H.pass_max = c;
    H.pass_sum += c;
    H.pass_n++;
    if (H.pass_cmd) {
        if (c > H.pass_cmd_max)
            H.pass_cmd_max = c;
        H.pass_cmd_sum += c;
        H.pass_cmd_n++;
    }
}

static void pass_wdr(uint32_t pc)
{
    if (pc != H.pass_pc)
        H.pass_open = 0;             /* a start-up WDR: nothing to count */
    pass_end();
    H.pass_open = 1;
    H.pass_pc = pc;
    H.pass_cmd = 0;
    H.pass_start = H.avr->cycle;
    H.pass_isr_base = H.isr_cycles_total;
}

static void account(uint32_t pc_before, uint16_t op)
{
    avr_t *avr = H.avr;
    if (!H.in_isr && op == OP_WDR)
        pass_wdr(pc_before);
    if (!H.in_isr && H.command_pc && avr->pc == H.command_pc)
        H.pass_cmd = 1;
    if (H.in_isr && op == OP_RETI) {
        uint64_t c = avr->cycle - H.isr_start + ISR_RESPONSE_CYCLES;
        H.in_isr = 0;
        H.isr_cycles_total += c;
        if (c > H.isr_max[H.isr_vec])
            H.isr_max[H.isr_vec] = c;
        H.isr_sum[H.isr_vec] += c;
        H.isr_n[H.isr_vec]++;
        if (H.isr_vec == VEC_INT0 && !H.after_int0) {
            H.after_int0 = 1;
            H.span_start = avr->cycle;
            H.span_isr_base = H.isr_cycles_total;
        }
        return;
    }
    if (!H.in_isr && avr->pc > 0 && avr->pc < N_VECTORS * 4 && (avr->pc & 3) == 0 &&
        pc_before >= N_VECTORS * 4) {
        H.in_isr = 1;
        H.isr_vec = (int)(avr->pc / 4);
        H.isr_start = avr->cycle;
        return;
    }
    if (!H.in_isr && op == OP_SLEEP)
        pass_end();
    if (!H.in_isr && H.after_int0 && op == OP_SLEEP) {
        uint64_t c = avr->cycle - H.span_start - (H.isr_cycles_total - H.span_isr_base);
        H.after_int0 = 0;
        if (c > H.loop_max)
            H.loop_max = c;
        H.loop_sum += c;
        H.loop_n++;
    }
}

static void print_stats(void)
{
    for (int v = 1; v < N_VECTORS; v++)
        if (H.isr_n[v])
            say("stats isr %s max %llu mean %.1f count %llu", vector_names[v],
                (unsigned long long)H.isr_max[v], (double)H.isr_sum[v] / (double)H.isr_n[v],
                (unsigned long long)H.isr_n[v]);
    if (H.loop_n)
        say("stats loop max %llu mean %.1f count %llu", (unsigned long long)H.loop_max,
            (double)H.loop_sum / (double)H.loop_n, (unsigned long long)H.loop_n);
    if (H.pass_n)
        say("stats pass max %llu mean %.1f count %llu", (unsigned long long)H.pass_max,
            (double)H.pass_sum / (double)H.pass_n, (unsigned long long)H.pass_n);
    if (H.pass_cmd_n)
        say("stats pass_cmd max %llu mean %.1f count %llu", (unsigned long long)H.pass_cmd_max,
            (double)H.pass_cmd_sum / (double)H.pass_cmd_n, (unsigned long long)H.pass_cmd_n);
    say("stats sensor samples %u reads %u nacked %u resets %u unread %u "
        "read_latency_max_us %.4f read_latency_mean_us %.4f",
        H.mpu.samples, H.mpu.reads, H.mpu.nacked, H.mpu.resets, H.mpu.unread,
        (double)H.mpu.latency_max / (F_CPU / 1e6),
        H.mpu.latency_n ? (double)H.mpu.latency_sum / (double)H.mpu.latency_n / (F_CPU / 1e6)
                        : 0.0);
    say("stats sim seconds %.3f wall %.3f resets %llu pty_dropped %llu host_frames %llu",
        (double)now_us() * 1e-6, wall_s(), (unsigned long long)H.resets,
        (unsigned long long)H.out_dropped, (unsigned long long)H.inj_sent);
}

static void usage(const char *argv0)
{
    fprintf(stderr,
            "usage: %s [options] FIRMWARE.elf\n"
            "  --motion FILE        truth: lines 't gx gy gz ax ay az' (s, rad/s, m/s²)\n"
            "  --speed X            simulated/real time ratio (default 1, 0 = unpaced)\n"
            "  --duration S         stop after S simulated seconds\n"
            "  --fault nack:T_MS:DUR_MS | stuck:T_MS:CLOCKS | hang:T_MS:DUR_MS\n"
            "                       inject a bus fault at simulated time T\n"
            "  --noise GYR_RAD_S:ACC_M_S2   white noise on the readings (1 sigma)\n"
            "  --link PATH          also make PATH a symlink to the pty\n"
            "  --no-sensor          no MPU-6050 answers on the bus\n"
            "  --host-frames PERIOD_US:START_US:HEX[,HEX...]\n"
            "                       feed these wire frames (delimiter included) into the UART,\n"
            "                       one every PERIOD_US of simulated time from START_US, in turn\n",
            argv0);
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"motion", required_argument, 0, 'm'}, {"speed", required_argument, 0, 's'},
        {"duration", required_argument, 0, 'd'}, {"fault", required_argument, 0, 'f'},
        {"noise", required_argument, 0, 'n'}, {"link", required_argument, 0, 'l'},
        {"no-sensor", no_argument, 0, 'x'}, {"host-frames", required_argument, 0, 'j'},
        {"help", no_argument, 0, 'h'}, {0, 0, 0, 0}};
    const char *motion_path = NULL, *link_path = NULL;
    double gyr_noise = 0, acc_noise = 0;
    int no_sensor = 0;
    H.speed = 1.0;
    motion_init(&H.motion);
    int c;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'm': motion_path = optarg; break;
        case 's': H.speed = atof(optarg); break;
        case 'd': H.duration_s = atof(optarg); break;
        case 'l': link_path = optarg; break;
        case 'x': no_sensor = 1; break;
        case 'j':
            if (parse_host_frames(optarg) != 0) {
                fprintf(stderr, "--host-frames %s: want PERIOD_US:START_US:HEX[,HEX...] "
                        "(at most 8 frames of 64 bytes)\n", optarg);
                return 2;
            }
            break;
        case 'n':
            if (sscanf(optarg, "%lf:%lf", &gyr_noise, &acc_noise) != 2) {
                fprintf(stderr, "--noise %s: want GYR_RAD_S:ACC_M_S2\n", optarg);
                return 2;
            }
            break;
        case 'f': {
            unsigned t, a;
            char kind[16];
            int k = -1;
            if (H.n_faults < 16 && sscanf(optarg, "%15[a-z]:%u:%u", kind, &t, &a) == 3)
                k = !strcmp(kind, "nack") ? 0 : !strcmp(kind, "stuck") ? 1
                    : !strcmp(kind, "hang") ? 2 : -1;
            if (k < 0) {
                fprintf(stderr, "--fault %s: want nack:T_MS:DUR_MS, stuck:T_MS:CLOCKS or "
                        "hang:T_MS:DUR_MS\n", optarg);
                return 2;
            }
            H.faults[H.n_faults++] = (scheduled_fault_t){
                .at_us = (uint64_t)t * 1000u + 1, .kind = k, .arg = a};
            break;
        }
        default: usage(argv[0]); return c == 'h' ? 0 : 2;
        }
    }
    if (optind != argc - 1) {
        usage(argv[0]);
        return 2;
    }
    if (motion_path && motion_load(&H.motion, motion_path) != 0)
        return 2;

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(argv[optind], &fw) != 0) {
        fprintf(stderr, "%s: cannot read the firmware ELF\n", argv[optind]);
        return 2;
    }
    H.avr = avr_make_mcu_by_name("atmega328p");
    if (!H.avr) {
        fprintf(stderr, "simavr has no atmega328p core\n");
        return 2;
    }
    avr_init(H.avr);
    H.avr->log = LOG_ERROR;
    H.avr->frequency = F_CPU;
    avr_load_firmware(H.avr, &fw);
    for (uint32_t i = 0; i < fw.symbolcount; i++)
        if (strcmp(fw.symbol[i]->symbol, "command_handle") == 0)
            H.command_pc = fw.symbol[i]->addr;
    if (!H.command_pc)
        fprintf(stderr, "warning: no command_handle symbol; pass_cmd statistics off\n");
    H.avr->frequency = F_CPU;        /* the ELF carries no .mmcu section */
    H.avr->sleep = no_sleep;

    /* UART: no stdio echo, no poll-sleeping; bytes go to the pty. */
    uart_quiet();
    H.uart_in = avr_io_getirq(H.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            uart_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            uart_xoff, NULL);

    if (openpty(&H.pty_master, &H.pty_slave, H.pty_name, NULL, NULL) != 0) {
        perror("openpty");
        return 2;
    }
    struct termios tio;
    tcgetattr(H.pty_slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(H.pty_slave, TCSANOW, &tio);
    /* The slave stays open here, so a host closing and reopening the port
     * never makes the master side see a hang-up. */
    fcntl(H.pty_master, F_SETFL, fcntl(H.pty_master, F_GETFL) | O_NONBLOCK);
    if (link_path) {
        unlink(link_path);
        if (symlink(H.pty_name, link_path) != 0) {
            perror(link_path);
            return 2;
        }
    }

    timer1_find();
    if (!H.timer1)
        fprintf(stderr, "warning: simavr timer 1 not found; servo pulse widths will not follow OCR1x\n");
    mpu6050_sim_attach(&H.mpu, H.avr, &H.motion, 0x68);
    H.mpu.event = mpu_event;
    H.mpu.gyr_noise_rad_s = gyr_noise;
    H.mpu.acc_noise_m_s2 = acc_noise;
    if (no_sensor)
        H.mpu.nack_until = UINT64_MAX;   /* nothing answers at 0x68: an unplugged sensor */
    avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 1), servo_pin,
                            (void *)(intptr_t)0);
    avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 2), servo_pin,
                            (void *)(intptr_t)1);

    fcntl(STDIN_FILENO, F_SETFL, fcntl(STDIN_FILENO, F_GETFL) | O_NONBLOCK);
    H.stdin_open = 1;
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGPIPE, SIG_IGN);
    clock_gettime(CLOCK_MONOTONIC, &H.wall0);
    avr_cycle_timer_register_usec(H.avr, POLL_US, poll_tick, NULL);
    inject_schedule();
    say("pty %s", H.pty_name);
    /* CLOCK_MONOTONIC at simulated time 0: Python's time.monotonic() on Linux. */
    say("ready %.6f", (double)H.wall0.tv_sec + 1e-9 * (double)H.wall0.tv_nsec);

    int state = cpu_Running;
    while (!H.quit) {
        uint32_t pc = H.avr->pc;
        uint16_t op = (uint16_t)(H.avr->flash[pc] | (H.avr->flash[pc + 1] << 8));
        /* simavr 1.6 leaves TWINT set when the firmware writes a one to it,
         * which on the chip clears it (datasheet §22.9.2; fixed in later
         * simavr). Spot "sts TWCR, rN" with bit 7 set and clear the flag
         * after the instruction, unless the TWI module raised a new status
         * within the same step. */
        int twint_write = 0;
        uint16_t sts_addr = 0;
        if ((op & 0xFE0F) == 0x9200) {
            sts_addr = (uint16_t)(H.avr->flash[pc + 2] | (H.avr->flash[pc + 3] << 8));
            twint_write = sts_addr == TWCR_ADDR && (H.avr->data[(op >> 4) & 0x1F] & 0x80);
        }
        uint32_t status_seq = H.mpu.status_seq;
        state = avr_run(H.avr);
        if ((twint_write && H.mpu.status_seq == status_seq) || mpu6050_sim_scl_held(&H.mpu))
            H.avr->data[TWCR_ADDR] &= 0x7F;    /* a hang fault: no bus step completes */
        if (sts_addr == TCCR1A_ADDR || (sts_addr >= OCR1AL_ADDR && sts_addr <= OCR1AL_ADDR + 3))
            timer1_written(sts_addr);
        if (sts_addr == TCCR1A_ADDR + 1 && (H.avr->data[TCCR1A_ADDR + 1] & 7)) {
            /* Timer1 clocked: the firmware's microsecond clock reads 0 here, which
             * maps device timestamps onto simulated time exactly. */
            say("event clock-start %.4f", (double)H.avr->cycle / (F_CPU / 1e6));
        }
        if (state == cpu_Done || state == cpu_Crashed)
            break;
        if (H.avr->pc == 0 && pc != 0) {
            /* A watchdog reset: simavr's avr_reset() drops every cycle timer and
             * resets the peripherals, so the harness re-attaches its own. */
            H.resets++;
            H.in_isr = 0;
            H.after_int0 = 0;
            H.pass_open = 0;
            say("reset %llu", (unsigned long long)now_us());
            after_reset();
        }
        account(pc, op);
    }
    pump_pty();
    print_stats();
    if (state == cpu_Crashed)
        say("error firmware crashed at pc 0x%04x", H.avr->pc);
    if (link_path)
        unlink(link_path);
    avr_terminate(H.avr);
    motion_free(&H.motion);
    return state == cpu_Crashed ? 1 : 0;
}
