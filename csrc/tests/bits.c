/* Bit-level fingerprint of the compiled core: runs the classic filters (Madgwick, Mahony,
 * complementary; 9D and 6D) over a deterministic 2000-sample motion with noise and prints
 * every output quaternion as the hex of its IEEE-754 doubles. Built for the host and for
 * aarch64 with the same flags as setup.py (-O3 -ffp-contract=off -fno-fast-math ...),
 * `make test-aarch64` runs both and requires identical output: the C core gives the same
 * bits on x86-64 and on a Raspberry Pi's CPU (qemu-user runs the aarch64 instructions).
 *
 * usage: bits > fingerprint.txt */
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "gk_complementary.h"
#include "gk_madgwick.h"
#include "gk_mahony.h"

static uint32_t rng_state = 0x2545F491u;
static double noise(void) /* xorshift32 -> [-0.5, 0.5), exact in binary */
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return (double)(rng_state >> 8) / 16777216.0 - 0.5;
}

static void put(const char *name, int k, const GkQuaternion *q)
{
    uint64_t b[4];
    memcpy(&b[0], &q->w, 8);
    memcpy(&b[1], &q->x, 8);
    memcpy(&b[2], &q->y, 8);
    memcpy(&b[3], &q->z, 8);
    printf("%s %d %016" PRIx64 " %016" PRIx64 " %016" PRIx64 " %016" PRIx64 "\n", name, k, b[0], b[1], b[2],
           b[3]);
}

int main(void)
{
    GkMadgwickSettings ms = {0.1};
    GkMahonySettings hs = {1.0, 0.01, 0.1};
    GkComplementarySettings cs = {1.0, 5.0, 9.81, 0.1, 0.3};
    GkMadgwick m9, m6;
    GkMahony h9, h6;
    GkComplementary c9, c6;
    gk_madgwick_init(&m9, &ms);
    gk_madgwick_init(&m6, &ms);
    gk_mahony_init(&h9, &hs);
    gk_mahony_init(&h6, &hs);
    gk_complementary_init(&c9, &cs);
    gk_complementary_init(&c6, &cs);
    const double dt = 0.005;
    for (int k = 0; k < 2000; k++) {
        double t = k * dt;
        double gyr[3] = {0.8 * sin(1.3 * t) + 0.01 * noise(), 0.5 * cos(0.7 * t) + 0.01 * noise(),
                         0.3 * sin(0.4 * t + 1.0) + 0.01 * noise()};
        double acc[3] = {0.3 * sin(0.9 * t) + 0.05 * noise(), 0.2 * cos(1.1 * t) + 0.05 * noise(),
                         9.81 + 0.05 * noise()};
        double mag[3] = {20.0 + 0.5 * noise(), 3.0 + 0.5 * noise(), -40.0 + 0.5 * noise()};
        gk_madgwick_update(&m9, gyr, acc, mag, dt, true);
        gk_madgwick_update(&m6, gyr, acc, NULL, dt, true);
        gk_mahony_update(&h9, gyr, acc, mag, dt, true);
        gk_mahony_update(&h6, gyr, acc, NULL, dt, true);
        gk_complementary_update(&c9, gyr, acc, mag, dt, true);
        gk_complementary_update(&c6, gyr, acc, NULL, dt, true);
        put("madgwick9", k, &m9.q);
        put("madgwick6", k, &m6.q);
        put("mahony9", k, &h9.q);
        put("mahony6", k, &h6.q);
        put("complementary9", k, &c9.q);
        put("complementary6", k, &c6.q);
    }
    return 0;
}
