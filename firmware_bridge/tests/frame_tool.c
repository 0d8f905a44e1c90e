/* Line-oriented front end to the portable core's frame codec, for differential
 * tests against the Python codec (tests/firmware/test_codec_crosscheck.py).
 *
 *   e TYPE SEQ T_US PAYLOAD_HEX|-   ->  WIRE_HEX (delimiter included)
 *   d WIRE_HEX                      ->  ok TYPE SEQ T_US PAYLOAD_HEX|-   or   err NAME
 *
 * WIRE_HEX for "d" excludes the delimiter; one answer line per request line. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "frame.h"

static int unhex(const char *h, uint8_t *out, size_t max)
{
    if (strcmp(h, "-") == 0)
        return 0;
    size_t n = strlen(h);
    if (n % 2 || n / 2 > max)
        return -1;
    for (size_t i = 0; i < n / 2; i++) {
        unsigned v;
        if (sscanf(h + 2 * i, "%2x", &v) != 1)
            return -1;
        out[i] = (uint8_t)v;
    }
    return (int)(n / 2);
}

static void puthex(const uint8_t *b, size_t n)
{
    if (n == 0)
        fputc('-', stdout);
    for (size_t i = 0; i < n; i++)
        printf("%02x", b[i]);
}

int main(void)
{
    char line[4096];
    while (fgets(line, sizeof line, stdin)) {
        char op[4], a[1024];
        unsigned type;
        unsigned long seq, t;
        if (sscanf(line, "e %x %lu %lu %1023s", &type, &seq, &t, a) == 4) {
            uint8_t p[64], wire[FRAME_WIRE_MAX];
            int n = unhex(a, p, sizeof p);
            size_t w = n < 0 ? 0 : frame_encode((uint8_t)type, (uint16_t)seq, (uint32_t)t, p,
                                                (uint8_t)n, wire);
            if (w == 0)
                printf("err encode");
            else
                puthex(wire, w);
        } else if (sscanf(line, "%3s %1023s", op, a) == 2 && strcmp(op, "d") == 0) {
            uint8_t wire[512];
            bridge_frame_t f;
            int n = unhex(a, wire, sizeof wire);
            frame_status_t st = n < 0 ? FRAME_ERR_COBS : frame_decode(wire, (size_t)n, &f);
            if (st == FRAME_OK) {
                printf("ok %02x %u %lu ", f.type, f.seq, (unsigned long)f.t_us);
                puthex(f.payload, f.len);
            } else {
                printf("err %s", frame_status_name(st));
            }
        } else {
            printf("err request");
        }
        fputc('\n', stdout);
        fflush(stdout);
    }
    return 0;
}
