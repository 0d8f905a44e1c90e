/* Host unit tests of the portable core (built with -Wall -Wextra -Werror and
 * ASan/UBSan by `make test`), including the shared vector file of PROTOCOL.md:
 * every `frame` line must encode byte for byte and decode to its fields,
 * every `corrupt` line must be rejected with its error, and the receiver must
 * decode the frame that follows it.
 *
 * usage: test_core VECTOR_FILE */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cobs.h"
#include "command.h"
#include "crc16.h"
#include "frame.h"
#include "mpu6050.h"
#include "report.h"

static int failures;
static int checks;

#define CHECK(cond, ...)                                                     \
    do {                                                                     \
        checks++;                                                            \
        if (!(cond)) {                                                       \
            failures++;                                                      \
            fprintf(stderr, "%s:%d: FAIL %s: ", __FILE__, __LINE__, #cond);  \
            fprintf(stderr, __VA_ARGS__);                                    \
            fputc('\n', stderr);                                             \
        }                                                                    \
    } while (0)

/* Deterministic generator for the randomised cases (xorshift32). */
static unsigned rng_state = 0x2545F491u;
static unsigned rng(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return rng_state;
}

static void test_crc(void)
{
    const char *s = "123456789";
    CHECK(crc16((const uint8_t *)s, 9) == 0x29B1u, "check value %04x", crc16((const uint8_t *)s, 9));
    CHECK(crc16(NULL, 0) == 0xFFFFu, "empty crc is the init value");
    /* The byte-wise update against the definition (one bit at a time, MSB first),
     * for every running CRC and every byte. */
    unsigned mismatches = 0;
    for (unsigned crc = 0; crc <= 0xFFFFu; crc++) {
        for (unsigned byte = 0; byte <= 0xFFu; byte++) {
            uint16_t ref = (uint16_t)(crc ^ (byte << 8));
            for (int bit = 0; bit < 8; bit++)
                ref = (uint16_t)((ref & 0x8000u) ? ((unsigned)ref << 1) ^ 0x1021u : (unsigned)ref << 1);
            mismatches += crc16_update((uint16_t)crc, (uint8_t)byte) != ref;
        }
    }
    CHECK(mismatches == 0, "%u of 2^24 byte updates differ from the bitwise CRC", mismatches);
}

static void test_cobs(void)
{
    uint8_t in[300], enc[310], dec[310];
    for (int trial = 0; trial < 5000; trial++) {
        size_t n = rng() % 255u;
        for (size_t i = 0; i < n; i++) /* many zeros and zero runs */
            in[i] = (rng() % 3u == 0) ? 0 : (uint8_t)rng();
        size_t e = cobs_encode(in, n, enc);
        CHECK(e <= COBS_ENCODED_MAX(n), "encoded %zu > bound for %zu", e, n);
        CHECK(e == n + 1, "n <= 254 encodes to n + 1, got %zu for %zu", e, n);
        int has_zero = 0;
        for (size_t i = 0; i < e; i++)
            has_zero |= enc[i] == 0;
        CHECK(!has_zero, "encoded bytes contain 0x00");
        int d = cobs_decode(enc, e, dec);
        CHECK(d == (int)n && memcmp(in, dec, n) == 0, "round trip of %zu bytes gave %d", n, d);
    }
    /* Known encodings (Cheshire & Baker's examples). */
    const uint8_t z1[] = {0x00}, z1e[] = {0x01, 0x01};
    const uint8_t a[] = {0x11, 0x22, 0x00, 0x33}, ae[] = {0x03, 0x11, 0x22, 0x02, 0x33};
    CHECK(cobs_encode(z1, 1, enc) == 2 && memcmp(enc, z1e, 2) == 0, "encode 00");
    CHECK(cobs_encode(a, 4, enc) == 5 && memcmp(enc, ae, 5) == 0, "encode 11 22 00 33");
    /* Invalid: a code pointing past the end, and an embedded zero. */
    const uint8_t bad1[] = {0x05, 0x11, 0x22}, bad2[] = {0x03, 0x11, 0x00};
    CHECK(cobs_decode(bad1, 3, dec) < 0, "code past the end is rejected");
    CHECK(cobs_decode(bad2, 3, dec) < 0, "embedded zero is rejected");
}

static void test_frame_roundtrip(void)
{
    uint8_t wire[FRAME_WIRE_MAX];
    bridge_frame_t f;
    const uint8_t types[] = {FRAME_SAMPLE6, FRAME_SAMPLE9, FRAME_INFO, FRAME_STATUS, FRAME_ACK,
                             FRAME_SET_RATE, FRAME_REQUEST_INFO, FRAME_SET_SERVOS,
                             FRAME_REQUEST_STATUS};
    for (int trial = 0; trial < 3000; trial++) {
        uint8_t type = types[rng() % sizeof types];
        uint8_t len = (uint8_t)frame_payload_len(type);
        uint8_t payload[FRAME_PAYLOAD_MAX];
        for (uint8_t i = 0; i < len; i++)
            payload[i] = (rng() & 1u) ? 0 : (uint8_t)rng();
        uint16_t seq = (uint16_t)rng();
        uint32_t t = rng();
        size_t n = frame_encode(type, seq, t, payload, len, wire);
        CHECK(n == (size_t)len + 12u, "wire length %zu for payload %u", n, len);
        CHECK(wire[n - 1] == 0, "ends with the delimiter");
        frame_status_t st = frame_decode(wire, n - 1, &f);
        CHECK(st == FRAME_OK, "decode gave %s", frame_status_name(st));
        CHECK(f.type == type && f.seq == seq && f.t_us == t && f.len == len &&
                  memcmp(f.payload, payload, len) == 0, "fields survive the round trip");
        /* Any single flipped bit is caught (CRC-16 detects all 1-bit errors). */
        size_t at = rng() % (n - 1);
        wire[at] ^= (uint8_t)(1u << (rng() % 8u));
        st = frame_decode(wire, n - 1, &f);
        CHECK(st != FRAME_OK, "a flipped bit at %zu was accepted", at);
    }
    CHECK(frame_encode(FRAME_STATUS, 0, 0, wire, FRAME_PAYLOAD_MAX + 1, wire) == 0,
          "oversized payload refused");
}

static void test_receiver_resync(void)
{
    frame_rx_t rx;
    bridge_frame_t f;
    uint8_t wire[FRAME_WIRE_MAX];
    frame_rx_init(&rx);
    /* 70 bytes of garbage without a delimiter, then a frame: "long", then ok. */
    for (int i = 0; i < 70; i++)
        CHECK(frame_rx_push(&rx, 0x55, &f) == FRAME_PENDING, "pending");
    CHECK(frame_rx_push(&rx, 0x00, &f) == FRAME_ERR_LONG, "over 64 bytes is long");
    /* Exactly 64 bytes is not "long": it is decoded (and fails on its content). */
    for (int i = 0; i < 64; i++)
        frame_rx_push(&rx, 0x40, &f);
    frame_status_t at64 = frame_rx_push(&rx, 0x00, &f);
    CHECK(at64 != FRAME_ERR_LONG && at64 != FRAME_OK, "64 bytes gave %s", frame_status_name(at64));
    CHECK(frame_rx_push(&rx, 0x00, &f) == FRAME_EMPTY, "bare delimiter is empty");
    uint8_t p[2] = {200, 0};
    size_t n = frame_encode(FRAME_SET_RATE, 7, 0, p, 2, wire);
    frame_status_t st = FRAME_PENDING;
    for (size_t i = 0; i < n; i++)
        st = frame_rx_push(&rx, wire[i], &f);
    CHECK(st == FRAME_OK && f.type == FRAME_SET_RATE && f.seq == 7, "frame after garbage");
}

/* --- the vector file ---------------------------------------------------- */

static int hex_to_bytes(const char *hex, uint8_t *out, size_t max)
{
    if (strcmp(hex, "-") == 0)
        return 0;
    size_t n = strlen(hex);
    if (n % 2 || n / 2 > max)
        return -1;
    for (size_t i = 0; i < n / 2; i++) {
        unsigned v;
        if (sscanf(hex + 2 * i, "%2x", &v) != 1)
            return -1;
        out[i] = (uint8_t)v;
    }
    return (int)(n / 2);
}

static frame_status_t feed(frame_rx_t *rx, const uint8_t *wire, int n, bridge_frame_t *f)
{
    frame_status_t st = FRAME_PENDING;
    for (int i = 0; i < n; i++) {
        frame_status_t s = frame_rx_push(rx, wire[i], f);
        if (s != FRAME_PENDING)
            st = s;
    }
    return st;
}

static void test_vectors(const char *path)
{
    FILE *fp = fopen(path, "r");
    CHECK(fp != NULL, "cannot open vector file %s", path);
    if (!fp)
        return;
    char line[2048];
    int lineno = 0, frames = 0, corrupts = 0;
    uint8_t good_wire[FRAME_WIRE_MAX];
    int good_n = 0;
    /* Corrupt lines are checked after the file is read, each followed by the
     * first good frame, so the receiver's resynchronisation is tested too. */
    struct { int lineno; char name[64], error[32]; uint8_t wire[256]; int n; } bad[128];
    int nbad = 0;

    while (fgets(line, sizeof line, fp)) {
        lineno++;
        char *hash = strchr(line, '#');
        if (hash)
            *hash = 0;
        /* Split on whitespace: kind name then 2 (corrupt) or 5 (frame) fields. */
        char *tok[8];
        int k = 0;
        for (char *t = strtok(line, " \t\r\n"); t && k < 8; t = strtok(NULL, " \t\r\n"))
            tok[k++] = t;
        if (k == 0)
            continue;
        const char *kind = tok[0], *name = k > 1 ? tok[1] : "?";
        const char *a = k > 2 ? tok[2] : "", *b = k > 3 ? tok[3] : "", *c = k > 4 ? tok[4] : "";
        const char *d = k > 5 ? tok[5] : "", *e = k > 6 ? tok[6] : "";
        if (strcmp(kind, "frame") == 0) {
            CHECK(k == 7, "%s:%d: frame line needs 7 fields", path, lineno);
            if (k != 7)
                continue;
            unsigned type = (unsigned)strtoul(a, NULL, 16);
            unsigned long seq = strtoul(b, NULL, 10), t = strtoul(c, NULL, 10);
            uint8_t payload[64], want[128], got[FRAME_WIRE_MAX];
            int plen = hex_to_bytes(d, payload, sizeof payload);
            int wlen = hex_to_bytes(e, want, sizeof want);
            CHECK(plen >= 0 && plen <= (int)FRAME_PAYLOAD_MAX && wlen > 0,
                  "%s:%d %s: bad hex", path, lineno, name);
            if (plen < 0 || plen > (int)FRAME_PAYLOAD_MAX || wlen <= 0)
                continue;
            size_t n = frame_encode((uint8_t)type, (uint16_t)seq, (uint32_t)t, payload,
                                    (uint8_t)plen, got);
            CHECK(n == (size_t)wlen && memcmp(got, want, n) == 0,
                  "%s:%d %s: encoding differs from WIRE_HEX", path, lineno, name);
            bridge_frame_t f;
            frame_rx_t rx;
            frame_rx_init(&rx);
            frame_status_t st = feed(&rx, want, wlen, &f);
            CHECK(st == FRAME_OK && f.type == type && f.seq == seq && f.t_us == t &&
                      f.len == plen && memcmp(f.payload, payload, (size_t)plen) == 0,
                  "%s:%d %s: decode gave %s or wrong fields", path, lineno, name,
                  frame_status_name(st));
            if (!good_n) {
                memcpy(good_wire, want, (size_t)wlen);
                good_n = wlen;
            }
            frames++;
        } else if (strcmp(kind, "corrupt") == 0) {
            CHECK(k == 4, "%s:%d: corrupt line needs 4 fields", path, lineno);
            if (k != 4 || nbad >= (int)(sizeof bad / sizeof bad[0]))
                continue;
            bad[nbad].lineno = lineno;
            snprintf(bad[nbad].name, sizeof bad[nbad].name, "%s", name);
            snprintf(bad[nbad].error, sizeof bad[nbad].error, "%s", a);
            bad[nbad].n = hex_to_bytes(b, bad[nbad].wire, sizeof bad[nbad].wire);
            CHECK(bad[nbad].n > 0, "%s:%d %s: bad hex", path, lineno, name);
            if (bad[nbad].n > 0)
                nbad++;
        } else {
            CHECK(0, "%s:%d: unknown line kind %s", path, lineno, kind);
        }
    }
    fclose(fp);
    CHECK(good_n > 0, "%s has no frame line", path);
    for (int i = 0; i < nbad; i++) {
        frame_rx_t rx;
        bridge_frame_t f;
        frame_rx_init(&rx);
        frame_status_t st = feed(&rx, bad[i].wire, bad[i].n, &f);
        /* A corrupt line without its own trailing delimiter is closed here. */
        if (bad[i].wire[bad[i].n - 1] != 0)
            st = frame_rx_push(&rx, 0x00, &f);
        CHECK(strcmp(frame_status_name(st), bad[i].error) == 0,
              "%s:%d %s: want %s, got %s", path, bad[i].lineno, bad[i].name, bad[i].error,
              frame_status_name(st));
        st = feed(&rx, good_wire, good_n, &f);
        CHECK(st == FRAME_OK, "%s:%d %s: the next frame did not decode (%s)", path,
              bad[i].lineno, bad[i].name, frame_status_name(st));
        corrupts++;
    }
    printf("vectors: %d frame lines encoded and decoded, %d corrupt lines rejected\n", frames,
           corrupts);
    CHECK(frames > 0 && corrupts > 0, "vector file needs both kinds of line");
}

/* --- commands ----------------------------------------------------------- */

static bridge_settings_t default_settings(void)
{
    bridge_settings_t s = {
        .rate_hz = 200, .rate_max_hz = 1000,
        .servo_min_us = {1000, 900}, .servo_max_us = {2000, 2100},
        .servo_safe_us = {1500, 1400}, .host_timeout_ms = 500, .baud = 1000000,
        .acc_fs_sel = 1, .gyr_fs_sel = 1,
    };
    return s;
}

static bridge_frame_t cmd(uint8_t type, uint16_t seq, const uint8_t *p, uint8_t len)
{
    bridge_frame_t f = {.type = type, .seq = seq, .t_us = 0, .len = len};
    memcpy(f.payload, p, len);
    return f;
}

static void test_commands(void)
{
    bridge_settings_t s = default_settings();
    bridge_servo_state_t sv = {{0, 0}, 0, 0};
    command_result_t r;
    uint8_t p[4];

    put_u16le(p, 1200);
    put_u16le(p + 2, 1800);
    bridge_frame_t f = cmd(FRAME_SET_SERVOS, 0xBEEF, p, 4);
    CHECK(command_handle(&f, &s, &sv, &r) == ACK_ACCEPTED, "in-range servos accepted");
    CHECK(sv.pulse_us[0] == 1200 && sv.pulse_us[1] == 1800 && sv.armed && !sv.parked, "set");
    CHECK(r.ack[0] == FRAME_SET_SERVOS && r.ack[1] == 0 && get_u16le(&r.ack[2]) == 0xBEEF,
          "ACK echoes type and seq");
    CHECK(r.actions == CMD_APPLY_SERVOS, "only the PWM changes");

    put_u16le(p, 500);
    put_u16le(p + 2, 2500);
    f = cmd(FRAME_SET_SERVOS, 1, p, 4);
    CHECK(command_handle(&f, &s, &sv, &r) == ACK_CLAMPED, "out of range is clamped");
    CHECK(sv.pulse_us[0] == 1000 && sv.pulse_us[1] == 2100, "to each output's own limits");

    put_u16le(p, 0);
    put_u16le(p + 2, 950);
    f = cmd(FRAME_SET_SERVOS, 2, p, 4);
    CHECK(command_handle(&f, &s, &sv, &r) == ACK_ACCEPTED, "0 (off) is not clamped");
    CHECK(sv.pulse_us[0] == 0 && sv.pulse_us[1] == 950, "off and in range");

    f = cmd(FRAME_SET_SERVOS, 3, p, 2);
    CHECK(command_handle(&f, &s, &sv, &r) == ACK_BAD_LENGTH && r.actions == 0, "bad length");
    f = cmd(0x7F, 4, p, 0);
    CHECK(command_handle(&f, &s, &sv, &r) == ACK_UNKNOWN_TYPE && r.actions == 0, "unknown");
    f = cmd(FRAME_SAMPLE6, 4, p, 0);
    CHECK(command_handle(&f, &s, &sv, &r) == ACK_UNKNOWN_TYPE, "device types are not commands");

    put_u16le(p, 500);
    f = cmd(FRAME_SET_RATE, 5, p, 2);
    CHECK(command_handle(&f, &s, &sv, &r) == ACK_ACCEPTED && s.rate_hz == 500, "500 Hz");
    CHECK(r.actions == (CMD_APPLY_RATE | CMD_SEND_INFO), "rate change: reprogram and INFO");
    put_u16le(p, 300);
    f = cmd(FRAME_SET_RATE, 6, p, 2);
    command_handle(&f, &s, &sv, &r);
    CHECK(s.rate_hz == 333, "300 Hz rounds to the divider grid: 333, got %u", s.rate_hz);
    CHECK(r.ack[1] == ACK_ACCEPTED, "rounding is not clamping");
    s.rate_max_hz = 398;
    put_u16le(p, 1000);
    f = cmd(FRAME_SET_RATE, 7, p, 2);
    CHECK(command_handle(&f, &s, &sv, &r) == ACK_CLAMPED && s.rate_hz <= 398 && s.rate_hz == 333,
          "above the link budget: clamped to 333, got %u", s.rate_hz);
    put_u16le(p, 0);
    f = cmd(FRAME_SET_RATE, 8, p, 2);
    CHECK(command_handle(&f, &s, &sv, &r) == ACK_BAD_VALUE && r.actions == 0, "0 Hz is bad");

    f = cmd(FRAME_REQUEST_INFO, 9, p, 0);
    CHECK(command_handle(&f, &s, &sv, &r) == ACK_ACCEPTED && r.actions == CMD_SEND_INFO, "info");
    f = cmd(FRAME_REQUEST_STATUS, 9, p, 0);
    CHECK(command_handle(&f, &s, &sv, &r) == ACK_ACCEPTED && r.actions == CMD_SEND_STATUS,
          "status");
}

static void test_timeout(void)
{
    bridge_settings_t s = default_settings();
    bridge_servo_state_t sv = {{1200, 1800}, 1, 0};
    /* Wrap-safe: the host spoke just before the ms clock wrapped. */
    uint32_t last = 0xFFFFFF00u;
    CHECK(!servo_check_timeout(&sv, &s, last + 500u, last), "500 ms is not past 500 ms");
    CHECK(sv.pulse_us[0] == 1200, "still commanded");
    CHECK(servo_check_timeout(&sv, &s, last + 501u, last), "501 ms parks, across the wrap");
    CHECK(sv.pulse_us[0] == 1500 && sv.pulse_us[1] == 1400 && sv.parked && !sv.armed,
          "both at their safe pulse");
    CHECK(!servo_check_timeout(&sv, &s, last + 5000u, last), "parks once");
    bridge_servo_state_t idle = {{0, 0}, 0, 0};
    CHECK(!servo_check_timeout(&idle, &s, 100000u, 0), "never commanded: outputs stay off");
}

static void test_mpu6050(void)
{
    const uint8_t raw[14] = {0x40, 0x00, 0xC0, 0x00, 0x00, 0x01, 0xF0, 0xB0,
                             0x80, 0x00, 0x7F, 0xFF, 0xFF, 0xFF};
    mpu6050_sample_t s;
    mpu6050_decode(raw, &s);
    CHECK(s.v[0] == 16384 && s.v[1] == -16384 && s.v[2] == 1 && s.v[3] == -3920 &&
              s.v[4] == -32768 && s.v[5] == 32767 && s.v[6] == -1, "big-endian decode");
    uint8_t p[14];
    mpu6050_sample6_payload(&s, p);
    CHECK(p[0] == 0x00 && p[1] == 0x40 && p[6] == 0xB0 && p[7] == 0xF0, "little-endian payload");
    CHECK(mpu6050_divider_for_rate(200, 1000) == 4 && mpu6050_rate_for_divider(4) == 200, "200");
    CHECK(mpu6050_divider_for_rate(1000, 1000) == 0, "1 kHz");
    CHECK(mpu6050_divider_for_rate(1000, 398) == 2, "ceiling 398 -> 333 Hz");
    CHECK(mpu6050_divider_for_rate(1, 1000) == 255, "slowest");
    for (unsigned r = 1; r <= 1200; r++) {
        uint8_t d = mpu6050_divider_for_rate((uint16_t)r, 443);
        CHECK(mpu6050_rate_for_divider(d) <= 443, "rate %u over the ceiling", r);
    }
    CHECK(mpu6050_acc_lsb_per_g[1] == 8192 && mpu6050_gyr_lsb_per_dps_x10[1] == 655, "scales");
}

static void test_reports(void)
{
    bridge_settings_t s = default_settings();
    uint8_t p[STATUS_LEN];
    report_info(0x68, 0, 0x08, &s, p);
    CHECK(p[0] == 0x68 && p[1] == INFO_HAS_SERVOS && get_u16le(&p[2]) == 200 &&
              get_u16le(&p[4]) == 8192 && get_u16le(&p[6]) == 655 && get_u16le(&p[8]) == 0 &&
              p[13] == 0x08 && get_u16le(&p[14]) == 10000, "INFO fields");
    bridge_counters_t c = {1, 2, 3, 4, 7, 1, 0};
    bridge_servo_state_t sv = {{1500, 0}, 0, 1};
    report_status(&c, &sv, p);
    CHECK(get_u32le(p) == 1 && get_u32le(p + 4) == 2 && get_u32le(p + 8) == 3 &&
              get_u32le(p + 12) == 4 && get_u16le(p + 16) == 1500 && get_u16le(p + 18) == 0 &&
              p[20] == (STATUS_PARKED | STATUS_RECOVERED) && p[21] == 7, "STATUS fields");
    CHECK(c.recovered_since_status == 0, "the recovered flag is cleared once reported");
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s VECTOR_FILE\n", argv[0]);
        return 2;
    }
    test_crc();
    test_cobs();
    test_frame_roundtrip();
    test_receiver_resync();
    test_vectors(argv[1]);
    test_commands();
    test_timeout();
    test_mpu6050();
    test_reports();
    printf("core tests: %d checks, %d failures\n", checks, failures);
    return failures ? 1 : 0;
}
