/* Consistent Overhead Byte Stuffing (Cheshire & Baker, IEEE/ACM Trans.
 * Networking 7(2), 1999). The encoded bytes contain no 0x00, so 0x00 can
 * delimit frames on the wire. */
#ifndef BRIDGE_COBS_H
#define BRIDGE_COBS_H

#include <stddef.h>
#include <stdint.h>

/* Bytes needed to encode n input bytes (n <= 254 in this protocol): n + 1. */
#define COBS_ENCODED_MAX(n) ((n) + 1u + (n) / 254u)

/* Encode len bytes of in into out (room for COBS_ENCODED_MAX(len)); returns
 * the encoded length. No delimiter is appended. in and out must not overlap. */
size_t cobs_encode(const uint8_t *in, size_t len, uint8_t *out);

/* Decode len encoded bytes (no delimiter) into out (room for len bytes).
 * Returns the decoded length, or -1 when the input is not valid COBS (a zero
 * byte, or a code byte that points past the end). */
int cobs_decode(const uint8_t *in, size_t len, uint8_t *out);

#endif
