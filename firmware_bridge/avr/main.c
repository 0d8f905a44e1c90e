/* gimbalkit bridge firmware: MPU-6050 over TWI -> framed samples over the
 * UART (PROTOCOL.md v1), two servo outputs on host command.
 *
 * Interrupts: INT0 (MPU-6050 data-ready: timestamp), TIMER1_OVF (clock),
 * USART_RX (host bytes), USART_UDRE (TX ring). Everything else runs in the
 * main loop, which sleeps (idle) when it has nothing to do and is guarded by
 * the watchdog. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>

#include "board.h"
#include "clock_pwm.h"
#include "command.h"
#include "frame.h"
#include "mpu6050.h"
#include "report.h"
#include "sensor.h"
#include "twi.h"
#include "uart.h"

/* MCUSR at boot (bit 0 power-on, 1 external, 2 brown-out, 3 watchdog).
 * Captured before main: after a watchdog reset the watchdog stays enabled
 * at its shortest period and must be turned off at once (datasheet §10.9.2). */
static uint8_t reset_cause __attribute__((section(".noinit")));

void early_init(void) __attribute__((naked, used, section(".init3")));
void early_init(void)
{
    reset_cause = MCUSR;
    MCUSR = 0;
    wdt_disable();
}

static bridge_settings_t settings = {
    .rate_hz = BOARD_RATE_HZ,
    .rate_max_hz = BOARD_RATE_MAX_HZ,
    .servo_min_us = {BOARD_SERVO_MIN_US, BOARD_SERVO_MIN_US},
    .servo_max_us = {BOARD_SERVO_MAX_US, BOARD_SERVO_MAX_US},
    .servo_safe_us = {BOARD_SERVO_SAFE_US, BOARD_SERVO_SAFE_US},
    .host_timeout_ms = BOARD_HOST_TIMEOUT_MS,
    .baud = BRIDGE_BAUD,
    .acc_fs_sel = BOARD_ACC_FS_SEL,
    .gyr_fs_sel = BOARD_GYR_FS_SEL,
};
static bridge_servo_state_t servo;
static bridge_counters_t counters;
static sensor_t sensor;
static frame_rx_t host_rx;
static uint16_t tx_seq;

/* Data-ready, written by the INT0 ISR. */
static volatile uint8_t drdy_pending;
static volatile uint32_t drdy_t_us;
static volatile uint8_t drdy_missed;   /* data-ready while the last was unread */

ISR(INT0_vect)
{
    uint32_t t = clock_micros();
    if (drdy_pending && drdy_missed < 255u)
        drdy_missed++;
    drdy_t_us = t;
    drdy_pending = 1;
}

/* Build and queue one frame; every frame takes a seq number, so a frame the
 * ring could not take shows on the host as a seq gap. Returns 1 if queued. */
static uint8_t send(uint8_t type, const uint8_t *payload, uint8_t len, uint32_t t_us)
{
    uint8_t wire[FRAME_WIRE_MAX];
    uint8_t n = (uint8_t)frame_encode(type, tx_seq++, t_us, payload, len, wire);
    if (uart_send(wire, n))
        return 1;
    counters.tx_overruns++;
    return 0;
}

/* Frames owed to the host besides samples (PROTOCOL.md, "Device scheduling"): an
 * ACK, then the INFO or STATUS it announces; a periodic STATUS joins the same
 * queue. A main-loop pass that read no sample sends at most one of them. */
enum { OUT_ACK = 1u << 0, OUT_INFO = 1u << 1, OUT_STATUS = 1u << 2 };
static uint8_t outbox;
static uint8_t ack_payload[ACK_LEN];
static uint32_t ack_t_us;            /* when the command was handled */

/* A queued frame goes out only when the TX ring keeps room for the next sample
 * after it, so answers never make a sample miss the ring; until then it waits
 * (the ring drains at the line rate, and UDRE wakes the loop). */
#define OUTBOX_ROOM (FRAME_WIRE_MAX + FRAME_WIRE_LEN(SAMPLE6_LEN))

static uint8_t outbox_ready(void)
{
    return outbox && uart_tx_free() >= OUTBOX_ROOM;
}

static void send_next(void)
{
    if (outbox & OUT_ACK) {
        outbox &= (uint8_t)~OUT_ACK;
        send(FRAME_ACK, ack_payload, ACK_LEN, ack_t_us);
    } else if (outbox & OUT_INFO) {
        outbox &= (uint8_t)~OUT_INFO;
        uint8_t p[INFO_LEN];
        report_info(sensor.chip_id, counters.sensor_fault, reset_cause, &settings, p);
        send(FRAME_INFO, p, INFO_LEN, clock_micros());
    } else if (outbox & OUT_STATUS) {
        outbox &= (uint8_t)~OUT_STATUS;
        uint8_t p[STATUS_LEN];
        report_status(&counters, &servo, p);
        send(FRAME_STATUS, p, STATUS_LEN, clock_micros());
    }
}

static void apply_servos(void)
{
    for (uint8_t i = 0; i < BRIDGE_SERVOS; i++)
        servo_output(i, servo.pulse_us[i]);
}

static uint32_t host_last_ms;

#ifdef BRIDGE_TEST_HOOKS
/* Test builds only (build/firmware_bridge_hooks.elf, never the flashed image): host
 * frame type 0x7E hangs the main loop with interrupts on, so the simavr tests can
 * watch the watchdog reset it. Not part of protocol v1. */
#define FRAME_TEST_HANG 0x7Eu
#endif

static void handle_host_frame(frame_status_t st, const bridge_frame_t *f, uint32_t now_ms)
{
#ifdef BRIDGE_TEST_HOOKS
    if (st == FRAME_OK && f->type == FRAME_TEST_HANG)
        for (;;) {
        }
#endif
    if (st != FRAME_OK) {
        counters.rx_errors++;
        if (st != FRAME_ERR_LENGTH)
            return;                        /* nothing trustworthy to answer */
    } else {
        host_last_ms = now_ms;
    }
    command_result_t r;
    command_handle(f, &settings, &servo, &r);
    for (uint8_t i = 0; i < ACK_LEN; i++)
        ack_payload[i] = r.ack[i];
    ack_t_us = clock_micros();
    outbox |= OUT_ACK;
    if (r.actions & CMD_APPLY_SERVOS)
        apply_servos();
    if (r.actions & CMD_APPLY_RATE)
        sensor_apply_rate(&sensor, &settings, &counters, now_ms);
    if (r.actions & CMD_SEND_INFO)
        outbox |= OUT_INFO;
    if (r.actions & CMD_SEND_STATUS)
        outbox |= OUT_STATUS;
}

/* Take received bytes until one host frame ends, and handle that frame. Only
 * with an empty outbox, so one ACK slot suffices and answers keep their order;
 * until then the bytes wait in the RX ring. */
static void receive(uint32_t now_ms)
{
    uint8_t b;
    bridge_frame_t f;
    while (uart_rx_pop(&b)) {
        frame_status_t st = frame_rx_push(&host_rx, b, &f);
        if (st != FRAME_PENDING && st != FRAME_EMPTY) {
            handle_host_frame(st, &f, now_ms);
            return;
        }
    }
}

/* Read and send the pending sample, if any; returns 1 when data-ready was pending. */
static uint8_t handle_sample(uint32_t now_ms)
{
    cli();
    uint8_t pending = drdy_pending;
    uint32_t t_us = drdy_t_us;
    uint8_t missed = drdy_missed;
    drdy_pending = 0;
    drdy_missed = 0;
    sei();
    counters.dropped_samples += missed;
    if (!pending)
        return 0;
    uint8_t raw[MPU6050_DATA_LEN];
    if (!sensor_read(&sensor, &counters, raw, now_ms)) {
        counters.dropped_samples++;
        return 1;
    }
    mpu6050_sample_t s;
    uint8_t p[SAMPLE6_LEN];
    mpu6050_decode(raw, &s);
    mpu6050_sample6_payload(&s, p);
    /* A sample the TX ring cannot take is counted in tx_overruns and shows on
     * the host as a seq gap; dropped_samples counts only data-ready events that
     * never became a frame (PROTOCOL.md), so nothing is counted twice. */
    send(FRAME_SAMPLE6, p, SAMPLE6_LEN, t_us);
    return 1;
}

int main(void)
{
    clock_pwm_init();
    uart_init(BRIDGE_BAUD);
    twi_init();
    /* INT0 on the rising edge of the MPU-6050's active-high INT pulse. */
    DDRD &= (uint8_t)~_BV(BOARD_DRDY_BIT);
    EICRA = _BV(ISC01) | _BV(ISC00);
    EIFR = _BV(INTF0);
    EIMSK = _BV(INT0);
    frame_rx_init(&host_rx);
    set_sleep_mode(SLEEP_MODE_IDLE);           /* timers, UART and TWI keep running */
    sei();

    /* One lone delimiter first: it ends whatever partial frame the host had
     * when this board reset (PROTOCOL.md, header section). */
    static const uint8_t delimiter = 0x00;
    uart_send(&delimiter, 1);
    uint32_t now_ms = clock_millis();
    sensor_begin(&sensor, &counters, now_ms);
    outbox = OUT_INFO;
    uint32_t next_status_ms = now_ms + 1000u;
    host_last_ms = now_ms;
    /* 250 ms: far above the slowest loop pass (a TWI read that times out on
     * every step, ~20 ms) and short enough to park the servos quickly. */
    wdt_enable(WDTO_250MS);

    /* One pass: the sample, whenever data-ready is pending; else at most one
     * other step (one queued frame, or one host frame received and handled). So
     * a data-ready waits for its read at most one such step, never for a sample
     * read plus a step (PROTOCOL.md, "Device scheduling"). */
    for (;;) {
        wdt_reset();
        now_ms = clock_millis();

        if (!handle_sample(now_ms)) {
            if (outbox_ready())
                send_next();
            else if (!outbox)
                receive(now_ms);
        }
        sensor_service(&sensor, &settings, &counters, now_ms);

        if (servo_check_timeout(&servo, &settings, now_ms, host_last_ms))
            apply_servos();
        if ((int32_t)(now_ms - next_status_ms) >= 0) {
            next_status_ms += 1000u;
            outbox |= OUT_STATUS;
        }

        /* Sleep until the next interrupt unless work is waiting; sei right
         * before sleep executes is atomic (datasheet §7.8), so no wake event is
         * lost between the check and the sleep. A frame waiting for ring room
         * sleeps too: the UDRE interrupt that frees room wakes the loop. */
        cli();
        if (!drdy_pending && !outbox_ready() && (outbox || !uart_rx_pending())) {
            sleep_enable();
            sei();
            sleep_cpu();
            sleep_disable();
        }
        sei();
    }
}
